; Grippers: robots with grippers carry balls between rooms. A typed, multi-robot
; variant of the IPC 1998 gripper domain, semantically the same as the version
; published with LLM+P, except that the ball type is called `thing` (the published
; file names it `object`, which PDDL reserves; psalm's loader renames it the same way).
; This file was written for psalm: same actions, parameters and literals, own layout.

(define (domain gripper-strips)
  (:requirements :strips :typing)

  (:types room thing robot gripper)

  (:predicates
    (at-robby ?r - robot ?x - room)                 ; robot ?r is in room ?x
    (at ?o - thing ?x - room)                       ; ball ?o lies in room ?x
    (free ?r - robot ?g - gripper)                  ; gripper ?g of robot ?r is empty
    (carry ?r - robot ?o - thing ?g - gripper))     ; robot ?r holds ?o in gripper ?g

  ;; Drive a robot from one room to another.
  (:action move
    :parameters (?r - robot ?from - room ?to - room)
    :precondition (at-robby ?r ?from)
    :effect (and (not (at-robby ?r ?from))
                 (at-robby ?r ?to)))

  ;; Grip a ball lying in the robot's room.
  (:action pick
    :parameters (?r - robot ?obj - thing ?room - room ?g - gripper)
    :precondition (and (free ?r ?g)
                       (at-robby ?r ?room)
                       (at ?obj ?room))
    :effect (and (not (free ?r ?g))
                 (not (at ?obj ?room))
                 (carry ?r ?obj ?g)))

  ;; Let go of a carried ball in the robot's room.
  (:action drop
    :parameters (?r - robot ?obj - thing ?room - room ?g - gripper)
    :precondition (and (at-robby ?r ?room)
                       (carry ?r ?obj ?g))
    :effect (and (not (carry ?r ?obj ?g))
                 (at ?obj ?room)
                 (free ?r ?g)))
)
