; Termes: a robot builds towers of blocks on a grid, climbing the blocks it has
; placed. The IPC 2018 termes domain, semantically the same as the version
; published with LLM+P.
; This file was written for psalm: same actions, parameters and literals, own layout.

(define (domain termes)
  (:requirements :typing :negative-preconditions)

  (:types numb position)

  (:predicates
    ;; changing facts
    (height ?p - position ?h - numb)      ; the tower at ?p is ?h blocks high
    (at ?p - position)                    ; the robot stands on ?p
    (has-block)                           ; the robot carries a block
    ;; static facts
    (succ ?n1 - numb ?n2 - numb)          ; ?n1 is one more than ?n2
    (neighbor ?p1 - position ?p2 - position)
    (is-depot ?p - position))             ; blocks are made and unmade at ?p

  ;; Step to a neighbouring position of the same height.
  (:action move
    :parameters (?from - position ?to - position ?h - numb)
    :precondition (and (at ?from)
                       (neighbor ?from ?to)
                       (height ?from ?h)
                       (height ?to ?h))
    :effect (and (at ?to) (not (at ?from))))

  ;; Climb onto a neighbouring position one block higher.
  (:action move-up
    :parameters (?from - position ?hfrom - numb ?to - position ?hto - numb)
    :precondition (and (at ?from)
                       (neighbor ?from ?to)
                       (height ?from ?hfrom)
                       (height ?to ?hto)
                       (succ ?hto ?hfrom))
    :effect (and (at ?to) (not (at ?from))))

  ;; Climb down to a neighbouring position one block lower.
  (:action move-down
    :parameters (?from - position ?hfrom - numb ?to - position ?hto - numb)
    :precondition (and (at ?from)
                       (neighbor ?from ?to)
                       (height ?from ?hfrom)
                       (height ?to ?hto)
                       (succ ?hfrom ?hto))
    :effect (and (at ?to) (not (at ?from))))

  ;; Put the carried block on a neighbouring tower as high as the robot's own.
  (:action place-block
    :parameters (?rpos - position ?bpos - position ?hbefore - numb ?hafter - numb)
    :precondition (and (has-block)
                       (at ?rpos)
                       (neighbor ?rpos ?bpos)
                       (not (is-depot ?bpos))
                       (height ?rpos ?hbefore)
                       (height ?bpos ?hbefore)
                       (succ ?hafter ?hbefore))
    :effect (and (not (has-block))
                 (not (height ?bpos ?hbefore))
                 (height ?bpos ?hafter)))

  ;; Take the top block off a neighbouring tower one block higher than the robot.
  (:action remove-block
    :parameters (?rpos - position ?bpos - position ?hbefore - numb ?hafter - numb)
    :precondition (and (not (has-block))
                       (at ?rpos)
                       (neighbor ?rpos ?bpos)
                       (height ?rpos ?hafter)
                       (height ?bpos ?hbefore)
                       (succ ?hbefore ?hafter))
    :effect (and (has-block)
                 (not (height ?bpos ?hbefore))
                 (height ?bpos ?hafter)))

  ;; Make a new block at the depot.
  (:action create-block
    :parameters (?p - position)
    :precondition (and (at ?p) (is-depot ?p) (not (has-block)))
    :effect (has-block))

  ;; Dispose of the carried block at the depot.
  (:action destroy-block
    :parameters (?p - position)
    :precondition (and (at ?p) (is-depot ?p) (has-block))
    :effect (not (has-block)))
)
