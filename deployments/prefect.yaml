# Leonid deployments (Prefect 3). Portable: no absolute paths; entrypoints are relative to
# the repository root (the parent of this folder).
#
#   leonid serve                      # serve every deployment below to $PREFECT_API_URL
#   leonid serve --only forecast-daily --only backtest
#   leonid trigger backtest --param scenario=... --wait
#
# `leonid serve` reads this file (name, entrypoint, description, tags, parameters,
# schedules, concurrency_limit) and ignores the work-pool fields, which are only for
# `prefect deploy --prefect-file deployments/prefect.yaml` (run from the repository root)
# with a process work pool:  prefect work-pool create leonid-process --type process
#
# Schedules are in UTC. Parameters are defaults; the UI's "Custom run" and
# `leonid trigger --param` override them per run. Every flow takes `artefacts`
# (default: $LEONID_ARTEFACTS, else the per-user cache folder).

name: leonid
prefect-version: 3.9.4

build: null
push: null
pull:
  # for `prefect deploy` + a process worker started anywhere: run flows from the checkout
  # named by $LEONID_PROJECT_DIR on the worker's machine
  - prefect.deployments.steps.set_working_directory:
      directory: "{{ $LEONID_PROJECT_DIR }}"

definitions:
  work_pool: &process_pool
    name: leonid-process
    work_queue_name: default

deployments:
  # --- daily operations: refresh inputs, then forecast the watch-list ------------------
  - name: space-weather-daily
    entrypoint: flows/refresh.py:refresh_space_weather_flow
    description: Refresh the observed space-weather history (F10.7, Ap) into the local cache.
    tags: [leonid, daily, refresh]
    schedules:
      - cron: "0 3 * * *"
        timezone: UTC
        active: true
    concurrency_limit: 1
    work_pool: *process_pool

  - name: tle-daily
    entrypoint: flows/ingest.py:ingest_flow
    description: Ingest the latest TLEs of the watch-list objects (per-object TLE tables).
    tags: [leonid, daily, ingest]
    parameters:
      watch_list: catalogs/watch_list.csv
    schedules:
      - cron: "30 3 * * *"
        timezone: UTC
        active: true
    concurrency_limit: 1
    work_pool: *process_pool

  - name: forecast-daily
    entrypoint: flows/forecast.py:forecast_flow
    description: >-
      Deorbit-date distribution for every object on the watch-list (latest TLEs -> C_B ->
      current MSFC forecast -> Monte Carlo propagation).
    tags: [leonid, daily, forecast]
    parameters:
      watch_list: catalogs/watch_list.csv
    schedules:
      - cron: "0 4 * * *"
        timezone: UTC
        active: true
    concurrency_limit: 1
    work_pool: *process_pool

  # --- the monthly MSFC solar-cycle forecast issue, checked daily ---------------------------
  # Daily, not "0 5 8 * *": a new issue is in the archive the day it is published (before
  # that day's forecast-daily run), a run requests only the months after the newest archived
  # issue, and the UI's deployment list shows "At 03:15 AM every day" in full -- a monthly
  # cron's description ("At 05:00 AM on day 8 of the month") does not fit its Schedules
  # column at 1600 px and shows as "+1".
  - name: msfc-daily
    entrypoint: flows/refresh.py:refresh_msfc_flow
    description: >-
      Check NASA MSFC for a new monthly solar-activity forecast issue and add it to the
      archive (requests only the months after the newest archived issue).
    tags: [leonid, daily, refresh]
    schedules:
      - cron: "15 3 * * *"
        timezone: UTC
        active: true
    concurrency_limit: 1
    work_pool: *process_pool

  # --- on demand (no schedule): trigger from the UI or `leonid trigger` -------------------
  - name: backtest
    entrypoint: flows/backtest.py:backtest_flow
    description: Backtest scenarios x dispersion sweeps over a set of decayed objects.
    tags: [leonid, on-demand, backtest]
    concurrency_limit: 1
    work_pool: *process_pool

  - name: ingest
    entrypoint: flows/ingest.py:ingest_flow
    description: TLE ingest stage alone.
    tags: [leonid, on-demand, stage]
    work_pool: *process_pool

  - name: cb
    entrypoint: flows/cb.py:cb_flow
    description: Ballistic-coefficient (C_B) estimation stage alone.
    tags: [leonid, on-demand, stage]
    work_pool: *process_pool

  - name: propagate
    entrypoint: flows/propagate.py:propagate_flow
    description: Monte Carlo propagation stage alone.
    tags: [leonid, on-demand, stage]
    work_pool: *process_pool

  - name: score
    entrypoint: flows/score.py:score_flow
    description: Scoring stage alone.
    tags: [leonid, on-demand, stage]
    work_pool: *process_pool

  - name: smoke-test
    entrypoint: flows/_demo.py:demo_flow
    description: >-
      Seconds-long check of the installation: two tiny stages through the artefact store
      on the configured task runner. Trigger it from the UI after `leonid serve`.
    tags: [leonid, on-demand, demo]
    parameters:
      altitudes_km: [400.0, 500.0, 600.0]
    work_pool: *process_pool
