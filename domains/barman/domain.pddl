; Barman: a two-handed robot bartender fills shot glasses from dispensers, mixes
; cocktails in a shaker and serves them. The IPC 2011 barman domain, semantically
; the same as the version published with LLM+P.
; This file was written for psalm: same actions, parameters and literals, own layout.

(define (domain barman)
  (:requirements :strips :typing)

  (:types
    hand level beverage dispenser container - object
    ingredient cocktail - beverage
    shot shaker - container)

  (:predicates
    ;; where containers are and what the hands do
    (ontable ?c - container)
    (holding ?h - hand ?c - container)
    (handempty ?h - hand)
    ;; what is in a container
    (empty ?c - container)
    (contains ?c - container ?b - beverage)
    (clean ?c - container)
    (used ?c - container ?b - beverage)
    ;; static facts
    (dispenses ?d - dispenser ?i - ingredient)
    (next ?l1 ?l2 - level)
    (cocktail-part1 ?c - cocktail ?i - ingredient)
    (cocktail-part2 ?c - cocktail ?i - ingredient)
    ;; the shaker's fill level and state
    (shaker-empty-level ?s - shaker ?l - level)
    (shaker-level ?s - shaker ?l - level)
    (unshaked ?s - shaker)
    (shaked ?s - shaker))

  ;; Pick a container up from the table with an empty hand.
  (:action grasp
    :parameters (?h - hand ?c - container)
    :precondition (and (handempty ?h) (ontable ?c))
    :effect (and (holding ?h ?c)
                 (not (handempty ?h))
                 (not (ontable ?c))))

  ;; Put a held container back on the table.
  (:action leave
    :parameters (?h - hand ?c - container)
    :precondition (holding ?h ?c)
    :effect (and (ontable ?c)
                 (handempty ?h)
                 (not (holding ?h ?c))))

  ;; Fill a clean, empty shot held in ?h1 from a dispenser; ?h2 works the dispenser.
  (:action fill-shot
    :parameters (?s - shot ?i - ingredient ?h1 ?h2 - hand ?d - dispenser)
    :precondition (and (holding ?h1 ?s)
                       (handempty ?h2)
                       (clean ?s)
                       (empty ?s)
                       (dispenses ?d ?i))
    :effect (and (contains ?s ?i)
                 (used ?s ?i)
                 (not (empty ?s))
                 (not (clean ?s))))

  ;; Fill again a shot that last held the same ingredient.
  (:action refill-shot
    :parameters (?s - shot ?i - ingredient ?h1 ?h2 - hand ?d - dispenser)
    :precondition (and (holding ?h1 ?s)
                       (handempty ?h2)
                       (used ?s ?i)
                       (empty ?s)
                       (dispenses ?d ?i))
    :effect (and (contains ?s ?i)
                 (not (empty ?s))))

  ;; Pour away whatever a held shot contains.
  (:action empty-shot
    :parameters (?h - hand ?p - shot ?b - beverage)
    :precondition (and (holding ?h ?p) (contains ?p ?b))
    :effect (and (empty ?p)
                 (not (contains ?p ?b))))

  ;; Wash an empty, used shot (needs the other hand free).
  (:action clean-shot
    :parameters (?s - shot ?b - beverage ?h1 ?h2 - hand)
    :precondition (and (holding ?h1 ?s)
                       (handempty ?h2)
                       (used ?s ?b)
                       (empty ?s))
    :effect (and (clean ?s)
                 (not (used ?s ?b))))

  ;; Pour a shot's ingredient into a clean, empty shaker, raising its level.
  (:action pour-shot-to-clean-shaker
    :parameters (?s - shot ?i - ingredient ?d - shaker ?h1 - hand ?l ?l1 - level)
    :precondition (and (holding ?h1 ?s)
                       (contains ?s ?i)
                       (clean ?d)
                       (empty ?d)
                       (shaker-level ?d ?l)
                       (next ?l ?l1))
    :effect (and (empty ?s)
                 (not (contains ?s ?i))
                 (contains ?d ?i)
                 (unshaked ?d)
                 (not (clean ?d))
                 (not (empty ?d))
                 (shaker-level ?d ?l1)
                 (not (shaker-level ?d ?l))))

  ;; Pour a shot's ingredient into a shaker that holds an unshaken mix.
  (:action pour-shot-to-used-shaker
    :parameters (?s - shot ?i - ingredient ?d - shaker ?h1 - hand ?l ?l1 - level)
    :precondition (and (holding ?h1 ?s)
                       (contains ?s ?i)
                       (unshaked ?d)
                       (shaker-level ?d ?l)
                       (next ?l ?l1))
    :effect (and (empty ?s)
                 (not (contains ?s ?i))
                 (contains ?d ?i)
                 (shaker-level ?d ?l1)
                 (not (shaker-level ?d ?l))))

  ;; Pour the cocktail left in a shaken shaker away.
  (:action empty-shaker
    :parameters (?h - hand ?s - shaker ?b - cocktail ?l ?l1 - level)
    :precondition (and (holding ?h ?s)
                       (shaked ?s)
                       (contains ?s ?b)
                       (shaker-level ?s ?l)
                       (shaker-empty-level ?s ?l1))
    :effect (and (empty ?s)
                 (not (contains ?s ?b))
                 (not (shaked ?s))
                 (shaker-level ?s ?l1)
                 (not (shaker-level ?s ?l))))

  ;; Wash an empty shaker (needs the other hand free).
  (:action clean-shaker
    :parameters (?h1 ?h2 - hand ?s - shaker)
    :precondition (and (holding ?h1 ?s)
                       (handempty ?h2)
                       (empty ?s))
    :effect (clean ?s))

  ;; Shake the two parts of a cocktail into the cocktail.
  (:action shake
    :parameters (?b - cocktail ?d1 ?d2 - ingredient ?s - shaker ?h1 ?h2 - hand)
    :precondition (and (holding ?h1 ?s)
                       (handempty ?h2)
                       (unshaked ?s)
                       (contains ?s ?d1)
                       (contains ?s ?d2)
                       (cocktail-part1 ?b ?d1)
                       (cocktail-part2 ?b ?d2))
    :effect (and (shaked ?s)
                 (not (unshaked ?s))
                 (contains ?s ?b)
                 (not (contains ?s ?d1))
                 (not (contains ?s ?d2))))

  ;; Pour one level of a shaken drink into a clean, empty shot.
  (:action pour-shaker-to-shot
    :parameters (?b - beverage ?d - shot ?h - hand ?s - shaker ?l ?l1 - level)
    :precondition (and (holding ?h ?s)
                       (shaked ?s)
                       (contains ?s ?b)
                       (clean ?d)
                       (empty ?d)
                       (shaker-level ?s ?l)
                       (next ?l1 ?l))
    :effect (and (contains ?d ?b)
                 (not (clean ?d))
                 (not (empty ?d))
                 (shaker-level ?s ?l1)
                 (not (shaker-level ?s ?l))))
)
