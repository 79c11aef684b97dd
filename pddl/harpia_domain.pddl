; Harpia's mission domain: PDDL 2.1, durative actions, numeric fluents, flat types.
;
; The readable source of truth of services/planning/model.py, which builds the same model
; through the unified-planning API (tests/unit/test_planning_model.py checks that writing the
; UP model back to PDDL gives this file, comments aside). The problem file (harpia plan
; --emit-pddl DIR) holds the objects, the route lengths and the metric (minimize total-time).
;
; Types are flat (TAMER rejects hierarchies): one `location` type; is_base / is_region tell
; bases from regions; "here" (the drone mid-leg) is a location that is neither.
; Units: metres, seconds, battery in % of the (health-scaled) usable capacity.
; battery_capacity = 100; discharge_rate = %/s in flight at cruise (the effective rate:
; the profile's / health, or fault detection's estimate); recharge_rate = %/s at a base.
; takeoff_time = the climb to transit altitude when landed, 0 in the air; climb_time = the
; descent when landing at a base. distance = obstacle-aware route length from path planning;
; base_distance = route length to the nearest base; survey_length / spray_length = the
; region's coverage patterns, as metres at cruise speed (a sortie's share when a goal is split
; into sorties: its location is then a chunk of the pattern, entered at its start and left from
; its end, so distances are directed). spray_litres = the agent a spray needs (area x rate);
; tank_level / tank_capacity in litres. tank_agent = agent_id of the loaded agent (0: empty);
; one agent at a time, refilling with another replaces it. Margins are parameters: region_margin (15 %)
; left on arriving at a region, base_margin (5 %) on arriving at a base, reserve (5 %) to be
; left at the nearest base after any action at a region.
; Battery and tank are consumed at start; `idle` makes the drone do one thing at a time.
(define (domain harpia-domain)
 (:requirements :strips :typing :negative-preconditions :equality :numeric-fluents :durative-actions)
 (:types location agent)
 (:predicates 
             (drone_at ?l - location)
             (is_base ?l - location)
             (is_region ?l - location)
             (landed)
             (idle)
             (camera_clean)
             (imaged ?r - location)
             (pulverized ?r - location ?a - agent)
 )
 (:functions 
             (battery)
             (battery_capacity)
             (discharge_rate)
             (recharge_rate)
             (velocity)
             (takeoff_time)
             (climb_time)
             (distance ?a_0 - location ?b - location)
             (base_distance ?l - location)
             (survey_length ?r - location)
             (spray_length ?r - location)
             (spray_litres ?r - location)
             (tank_level)
             (tank_capacity)
             (tank_agent)
             (agent_id ?a - agent)
             (refill_time)
             (clean_time)
             (region_margin)
             (base_margin)
             (reserve)
 )
 ; Fly to a region (taking off first when landed).
 (:durative-action go_to
  :parameters ( ?frm - location ?to - location)
  :duration (= ?duration (+ (takeoff_time) (/ (distance ?frm ?to) (velocity))))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?frm))
                 (at start (is_region ?to))
                 (at start (<= (region_margin) (- (battery) (* (+ (takeoff_time) (/ (distance ?frm ?to) (velocity))) (discharge_rate)))))
                 (at start (<= (reserve) (- (battery) (* (+ (climb_time) (+ (/ (base_distance ?to) (velocity)) (+ (takeoff_time) (/ (distance ?frm ?to) (velocity))))) (discharge_rate)))))
             )
  :effect (and
              (at start (not (idle)))
              (at start (not (drone_at ?frm)))
              (at start (not (landed)))
              (at start (decrease (battery) (* (+ (takeoff_time) (/ (distance ?frm ?to) (velocity))) (discharge_rate))))
              (at end (idle))
              (at end (drone_at ?to))
              (at end (assign (takeoff_time) 0))
          )
 )
 ; Fly to a base and land.
 (:durative-action go_to_base
  :parameters ( ?frm - location ?to - location)
  :duration (= ?duration (+ (climb_time) (+ (takeoff_time) (/ (distance ?frm ?to) (velocity)))))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?frm))
                 (at start (is_base ?to))
                 (at start (<= (base_margin) (- (battery) (* (+ (climb_time) (+ (takeoff_time) (/ (distance ?frm ?to) (velocity)))) (discharge_rate)))))
             )
  :effect (and
              (at start (not (idle)))
              (at start (not (drone_at ?frm)))
              (at start (not (landed)))
              (at start (decrease (battery) (* (+ (climb_time) (+ (takeoff_time) (/ (distance ?frm ?to) (velocity)))) (discharge_rate))))
              (at end (idle))
              (at end (drone_at ?to))
              (at end (landed))
              (at end (assign (takeoff_time) (climb_time)))
          )
 )
 ; Survey a region (needs a clean camera).
 (:durative-action take_image
  :parameters ( ?r - location)
  :duration (= ?duration (/ (survey_length ?r) (velocity)))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?r))
                 (at start (is_region ?r))
                 (at start (camera_clean))
                 (at start (<= (reserve) (- (battery) (* (+ (climb_time) (+ (/ (base_distance ?r) (velocity)) (/ (survey_length ?r) (velocity)))) (discharge_rate)))))
                 (at start (<= (region_margin) (- (battery) (* (/ (survey_length ?r) (velocity)) (discharge_rate)))))
             )
  :effect (and
              (at start (not (idle)))
              (at start (decrease (battery) (* (/ (survey_length ?r) (velocity)) (discharge_rate))))
              (at end (idle))
              (at end (imaged ?r))
          )
 )
 ; Spray a region with its agent: its litres from the tank; the camera gets dirty.
 (:durative-action pulverize_region
  :parameters ( ?r - location ?a - agent)
  :duration (= ?duration (/ (spray_length ?r) (velocity)))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?r))
                 (at start (is_region ?r))
                 (at start (<= (spray_litres ?r) (tank_level)))
                 (at start (= (tank_agent) (agent_id ?a)))
                 (at start (<= (reserve) (- (battery) (* (+ (climb_time) (+ (/ (base_distance ?r) (velocity)) (/ (spray_length ?r) (velocity)))) (discharge_rate)))))
                 (at start (<= (region_margin) (- (battery) (* (/ (spray_length ?r) (velocity)) (discharge_rate)))))
             )
  :effect (and
              (at start (not (idle)))
              (at start (decrease (battery) (* (/ (spray_length ?r) (velocity)) (discharge_rate))))
              (at start (decrease (tank_level) (spray_litres ?r)))
              (at end (idle))
              (at end (pulverized ?r ?a))
              (at end (not (camera_clean)))
          )
 )
 ; Recharge to full at a base, on the ground.
 (:durative-action recharge_battery
  :parameters ( ?b - location)
  :duration (= ?duration (/ (- (battery_capacity) (battery)) (recharge_rate)))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?b))
                 (at start (is_base ?b))
                 (at start (landed))
                 (at start (< (battery) (battery_capacity)))
             )
  :effect (and
              (at start (not (idle)))
              (at end (idle))
              (at end (assign (battery) (battery_capacity)))
          )
 )
 ; Fill the tank with an agent (replacing what it held).
 (:durative-action recharge_input
  :parameters ( ?b - location ?a - agent)
  :duration (= ?duration (refill_time))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?b))
                 (at start (is_base ?b))
                 (at start (landed))
             )
  :effect (and
              (at start (not (idle)))
              (at end (idle))
              (at end (assign (tank_agent) (agent_id ?a)))
              (at end (assign (tank_level) (tank_capacity)))
          )
 )
 ; Clean the camera at a base, on the ground.
 (:durative-action clean_camera
  :parameters ( ?b - location)
  :duration (= ?duration (clean_time))
  :condition (and 
                 (at start (idle))
                 (at start (drone_at ?b))
                 (at start (is_base ?b))
                 (at start (landed))
                 (at start (not (camera_clean)))
             )
  :effect (and
              (at start (not (idle)))
              (at end (idle))
              (at end (camera_clean))
          )
 )
)
