; Floortile: robots paint a grid of floor tiles, moving between tiles and painting
; the tile just above or just below them. The IPC 2011 floortile domain, created by
; Tomas de la Rosa, semantically the same as the version published with LLM+P but
; without its action costs (psalm learns plain STRIPS semantics).
; This file was written for psalm: same actions, parameters and literals, own layout.
;
; NOTE: the moves up, down, right and left share their names with the predicates
; that describe the grid. PDDL keeps actions and predicates apart, so this is legal.

(define (domain floor-tile)
  (:requirements :typing)

  (:types robot tile color)

  (:predicates
    (robot-at ?r - robot ?x - tile)
    (robot-has ?r - robot ?c - color)       ; the colour in the robot's spray gun
    (free-color ?r - robot)
    (available-color ?c - color)
    (clear ?x - tile)                       ; nobody stands on ?x and it is unpainted
    (painted ?x - tile ?c - color)
    ;; the grid: (up ?x ?y) means ?x lies just above ?y, and so on
    (up ?x - tile ?y - tile)
    (down ?x - tile ?y - tile)
    (right ?x - tile ?y - tile)
    (left ?x - tile ?y - tile))

  ;; Load a different colour into the spray gun.
  (:action change-color
    :parameters (?r - robot ?c - color ?c2 - color)
    :precondition (and (available-color ?c2) (robot-has ?r ?c))
    :effect (and (robot-has ?r ?c2) (not (robot-has ?r ?c))))

  ;; Paint the clear tile ?y just above the robot's tile ?x.
  (:action paint-up
    :parameters (?r - robot ?y - tile ?x - tile ?c - color)
    :precondition (and (robot-at ?r ?x)
                       (up ?y ?x)
                       (clear ?y)
                       (robot-has ?r ?c))
    :effect (and (painted ?y ?c) (not (clear ?y))))

  ;; Paint the clear tile ?y just below the robot's tile ?x.
  (:action paint-down
    :parameters (?r - robot ?y - tile ?x - tile ?c - color)
    :precondition (and (robot-at ?r ?x)
                       (down ?y ?x)
                       (clear ?y)
                       (robot-has ?r ?c))
    :effect (and (painted ?y ?c) (not (clear ?y))))

  ;; Move to the clear tile above.
  (:action up
    :parameters (?r - robot ?x - tile ?y - tile)
    :precondition (and (robot-at ?r ?x) (up ?y ?x) (clear ?y))
    :effect (and (not (robot-at ?r ?x)) (robot-at ?r ?y)
                 (not (clear ?y)) (clear ?x)))

  ;; Move to the clear tile below.
  (:action down
    :parameters (?r - robot ?x - tile ?y - tile)
    :precondition (and (robot-at ?r ?x) (down ?y ?x) (clear ?y))
    :effect (and (not (robot-at ?r ?x)) (robot-at ?r ?y)
                 (not (clear ?y)) (clear ?x)))

  ;; Move to the clear tile on the right.
  (:action right
    :parameters (?r - robot ?x - tile ?y - tile)
    :precondition (and (robot-at ?r ?x) (right ?y ?x) (clear ?y))
    :effect (and (not (robot-at ?r ?x)) (robot-at ?r ?y)
                 (not (clear ?y)) (clear ?x)))

  ;; Move to the clear tile on the left.
  (:action left
    :parameters (?r - robot ?x - tile ?y - tile)
    :precondition (and (robot-at ?r ?x) (left ?y ?x) (clear ?y))
    :effect (and (not (robot-at ?r ?x)) (robot-at ?r ?y)
                 (not (clear ?y)) (clear ?x)))
)
