; Blocks world with four operators, after the IPC 2000 domain (track 1, "4ops"),
; semantically the same as the version published with LLM+P.
; This file was written for psalm: same actions, parameters and literals, own layout.

(define (domain blocksworld-4ops)
  (:requirements :strips)

  (:predicates
    (on ?x ?y)        ; block ?x sits directly on block ?y
    (on-table ?x)     ; block ?x sits on the table
    (clear ?x)        ; nothing is on block ?x and the arm does not hold it
    (holding ?x)      ; the arm holds block ?x
    (arm-empty))      ; the arm holds nothing

  ;; Take a clear block from the table.
  (:action pickup
    :parameters (?ob)
    :precondition (and (arm-empty) (on-table ?ob) (clear ?ob))
    :effect (and (holding ?ob)
                 (not (arm-empty))
                 (not (on-table ?ob))
                 (not (clear ?ob))))

  ;; Set the held block down on the table.
  (:action putdown
    :parameters (?ob)
    :precondition (holding ?ob)
    :effect (and (not (holding ?ob))
                 (on-table ?ob)
                 (clear ?ob)
                 (arm-empty)))

  ;; Set the held block ?ob onto the clear block ?underob.
  (:action stack
    :parameters (?ob ?underob)
    :precondition (and (holding ?ob) (clear ?underob))
    :effect (and (not (holding ?ob))
                 (not (clear ?underob))
                 (on ?ob ?underob)
                 (clear ?ob)
                 (arm-empty)))

  ;; Take the clear block ?ob off the block ?underob.
  (:action unstack
    :parameters (?ob ?underob)
    :precondition (and (arm-empty) (clear ?ob) (on ?ob ?underob))
    :effect (and (holding ?ob)
                 (clear ?underob)
                 (not (on ?ob ?underob))
                 (not (clear ?ob))
                 (not (arm-empty))))
)
