// Optional comforts; the page reads the same without them.
(function () {
  "use strict";
  window.addEventListener("error", function (event) {
    var box = document.getElementById("report-script-error") || document.createElement("pre");
    box.id = "report-script-error";
    box.textContent += "script error: " + event.message + "\n";
    document.body.prepend(box);
  });

  // Expand or collapse every iteration of the timeline at once.
  var tools = document.getElementById("timeline-tools");
  [["expand all", true], ["collapse all", false]].forEach(function (pair) {
    var button = document.createElement("button");
    button.type = "button";
    button.textContent = pair[0];
    button.addEventListener("click", function () {
      document.querySelectorAll(".timeline details").forEach(function (d) { d.open = pair[1]; });
    });
    tools.appendChild(button);
  });

  // Hovering a legend entry highlights its curve.
  document.querySelectorAll(".belief-chart").forEach(function (figure) {
    figure.querySelectorAll(".legend li").forEach(function (item) {
      var curve = figure.querySelector('.curve[data-curve="' + item.dataset.curve + '"]');
      item.addEventListener("mouseenter", function () {
        figure.classList.add("highlighting");
        curve.classList.add("highlight");
      });
      item.addEventListener("mouseleave", function () {
        figure.classList.remove("highlighting");
        curve.classList.remove("highlight");
      });
    });
  });

  // A link to an iteration opens it.
  function openTarget() {
    var target = location.hash && document.getElementById(location.hash.slice(1));
    if (target && target.tagName === "DETAILS") { target.open = true; }
  }
  window.addEventListener("hashchange", openTarget);
  openTarget();

  var ready = document.createElement("span");
  ready.id = "report-script-ready";
  ready.hidden = true;
  document.body.appendChild(ready);
  document.documentElement.dataset.reportScript = "ready";
})();
