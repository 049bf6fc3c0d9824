; Tyreworld: change flat tyres, taking tools and a spare wheel from the boot. The
; classic tyreworld planning domain, semantically the same as the version published
; with LLM+P, with two declarations that version leaves out: the tools wrench, jack
; and pump are domain constants (its actions name them), and the predicates are typed.
; This file was written for psalm: same actions, parameters and literals, own layout.
;
; NOTE: the action `open` shares its name with the predicate `open`; PDDL keeps
; actions and predicates apart, so this is legal.

(define (domain tyreworld)
  (:requirements :strips :typing)

  (:types
    obj container hub - object
    tool wheel nut - obj)

  (:constants wrench jack pump - tool)

  (:predicates
    ;; the boot
    (open ?x - container)
    (closed ?x - container)
    (unlocked ?x - container)
    (in ?x - obj ?y - container)
    ;; what the agent carries
    (have ?x - obj)
    ;; nuts on hubs
    (loose ?x - nut ?y - hub)
    (tight ?x - nut ?y - hub)
    ;; hubs
    (on-ground ?x - hub)
    (not-on-ground ?x - hub)
    (fastened ?x - hub)
    (unfastened ?x - hub)
    (free ?x - hub)
    (on ?x - wheel ?y - hub)
    ;; wheels
    (inflated ?x - wheel)
    (not-inflated ?x - wheel)
    (intact ?x - wheel))

  ;; Open an unlocked, closed container.
  (:action open
    :parameters (?x - container)
    :precondition (and (closed ?x) (unlocked ?x))
    :effect (and (not (closed ?x)) (open ?x)))

  ;; Close an open container.
  (:action close
    :parameters (?x - container)
    :precondition (open ?x)
    :effect (and (not (open ?x)) (closed ?x)))

  ;; Take something out of an open container.
  (:action fetch
    :parameters (?x - obj ?y - container)
    :precondition (and (open ?y) (in ?x ?y))
    :effect (and (not (in ?x ?y)) (have ?x)))

  ;; Put something carried into an open container.
  (:action put-away
    :parameters (?x - obj ?y - container)
    :precondition (and (open ?y) (have ?x))
    :effect (and (not (have ?x)) (in ?x ?y)))

  ;; Loosen a tight nut with the wrench while the hub stands on the ground.
  (:action loosen
    :parameters (?x - nut ?y - hub)
    :precondition (and (on-ground ?y) (tight ?x ?y) (have wrench))
    :effect (and (not (tight ?x ?y)) (loose ?x ?y)))

  ;; Tighten a loose nut with the wrench while the hub stands on the ground.
  (:action tighten
    :parameters (?x - nut ?y - hub)
    :precondition (and (on-ground ?y) (loose ?x ?y) (have wrench))
    :effect (and (not (loose ?x ?y)) (tight ?x ?y)))

  ;; Raise a hub off the ground; the jack stays under it.
  (:action jack-up
    :parameters (?y - hub)
    :precondition (and (have jack) (on-ground ?y))
    :effect (and (not (have jack))
                 (not (on-ground ?y))
                 (not-on-ground ?y)))

  ;; Lower a raised hub and take the jack back.
  (:action jack-down
    :parameters (?y - hub)
    :precondition (not-on-ground ?y)
    :effect (and (not (not-on-ground ?y))
                 (on-ground ?y)
                 (have jack)))

  ;; Unscrew a loose nut from a raised hub.
  (:action undo
    :parameters (?x - nut ?y - hub)
    :precondition (and (have wrench)
                       (not-on-ground ?y)
                       (fastened ?y)
                       (loose ?x ?y))
    :effect (and (not (loose ?x ?y))
                 (not (fastened ?y))
                 (unfastened ?y)
                 (have ?x)))

  ;; Screw a carried nut loosely onto a raised hub.
  (:action do-up
    :parameters (?x - nut ?y - hub)
    :precondition (and (have wrench)
                       (have ?x)
                       (not-on-ground ?y)
                       (unfastened ?y))
    :effect (and (not (have ?x))
                 (not (unfastened ?y))
                 (fastened ?y)
                 (loose ?x ?y)))

  ;; Take the wheel off a raised, unfastened hub.
  (:action remove-wheel
    :parameters (?x - wheel ?y - hub)
    :precondition (and (not-on-ground ?y) (unfastened ?y) (on ?x ?y))
    :effect (and (not (on ?x ?y)) (free ?y) (have ?x)))

  ;; Put a carried wheel on a raised, unfastened, free hub.
  (:action put-on-wheel
    :parameters (?x - wheel ?y - hub)
    :precondition (and (have ?x)
                       (not-on-ground ?y)
                       (unfastened ?y)
                       (free ?y))
    :effect (and (not (have ?x)) (not (free ?y)) (on ?x ?y)))

  ;; Pump up an intact, flat wheel.
  (:action inflate
    :parameters (?x - wheel)
    :precondition (and (have pump) (intact ?x) (not-inflated ?x))
    :effect (and (not (not-inflated ?x)) (inflated ?x)))
)
