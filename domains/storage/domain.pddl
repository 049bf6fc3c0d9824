; Storage: hoists move crates from containers into depots, moving over store areas
; and a transit area. The IPC 2006 (IPC-5) Storage domain, propositional version,
; by Alfonso Gerevini and Alessandro Saetti; semantically the same as the version
; published with LLM+P.
; This file was written for psalm: same actions, parameters and literals, own layout.
; The published file gives `area` two parents and types the first argument of `in`
; as (either storearea crate); here `area` is a kind of `surface` only, and `in`
; takes any surface, which is how psalm's loader normalises the published file.

(define (domain storage-propositional)
  (:requirements :typing)

  (:types
    hoist surface place - object
    area crate - surface
    storearea transitarea - area
    container depot - place)

  (:predicates
    (at ?h - hoist ?a - area)               ; the hoist stands in area ?a
    (available ?h - hoist)                  ; the hoist carries nothing
    (lifting ?h - hoist ?c - crate)
    (on ?c - crate ?s - storearea)
    (clear ?s - storearea)                  ; no hoist and no crate in ?s
    (in ?x - surface ?p - place)            ; a store area or crate belongs to ?p
    (connected ?a1 ?a2 - area)
    (compatible ?c1 ?c2 - crate))

  ;; Lift the crate in store area ?a1 while standing in the neighbouring area ?a2.
  (:action lift
    :parameters (?h - hoist ?c - crate ?a1 - storearea ?a2 - area ?p - place)
    :precondition (and (available ?h)
                       (at ?h ?a2)
                       (connected ?a1 ?a2)
                       (on ?c ?a1)
                       (in ?a1 ?p))
    :effect (and (lifting ?h ?c)
                 (not (available ?h))
                 (not (on ?c ?a1))
                 (clear ?a1)
                 (not (in ?c ?p))))

  ;; Put the lifted crate down in the clear store area ?a1 next to the hoist.
  (:action drop
    :parameters (?h - hoist ?c - crate ?a1 - storearea ?a2 - area ?p - place)
    :precondition (and (lifting ?h ?c)
                       (at ?h ?a2)
                       (connected ?a1 ?a2)
                       (clear ?a1)
                       (in ?a1 ?p))
    :effect (and (available ?h)
                 (not (lifting ?h ?c))
                 (on ?c ?a1)
                 (not (clear ?a1))
                 (in ?c ?p)))

  ;; Move between two connected store areas.
  (:action move
    :parameters (?h - hoist ?from ?to - storearea)
    :precondition (and (at ?h ?from)
                       (connected ?from ?to)
                       (clear ?to))
    :effect (and (at ?h ?to)
                 (not (at ?h ?from))
                 (clear ?from)
                 (not (clear ?to))))

  ;; Leave a store area for the transit area.
  (:action go-out
    :parameters (?h - hoist ?from - storearea ?to - transitarea)
    :precondition (and (at ?h ?from) (connected ?from ?to))
    :effect (and (at ?h ?to)
                 (not (at ?h ?from))
                 (clear ?from)))

  ;; Enter a clear store area from the transit area.
  (:action go-in
    :parameters (?h - hoist ?from - transitarea ?to - storearea)
    :precondition (and (at ?h ?from)
                       (connected ?from ?to)
                       (clear ?to))
    :effect (and (at ?h ?to)
                 (not (at ?h ?from))
                 (not (clear ?to))))
)
