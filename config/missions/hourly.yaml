# An example mission: the shallow cast every hour from 06:00 UTC until stopped, none at night.
name: hourly_shallow
start: "2026-12-14T06:00:00Z"   # UTC
interval: 3600                  # s between casts
# count: 24                    # how many slots; left out: every hour until --stop-mission
casts:
  - file: ../casts/shallow.yaml # relative to this file; inlined by the loader
  - plan:                       # or a plan inline, as in config/casts/*.yaml
      start_depth: 0.0
      segments:
        - {depth: 4.0, hold_time: 30.0}
        - {depth: 0.0}
time_limit: 300                 # s per cast (default: the plan, a lead-in and a margin)
on_failure: retry_once          # retry_once | skip | surface_and_stop
start_window: 120               # s after its time a slot may still start
quiet:
  - {from: "22:00", to: "04:00"}   # UTC, may wrap midnight
tare_before_cast: false
