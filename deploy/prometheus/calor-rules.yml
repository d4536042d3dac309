# Recording and alerting rules for the Calor daemon's metrics
# (`calor serve --metrics ADDR`; docs/operations.md lists the series).
# Checked by `promtool check rules` and unit-tested by `promtool test rules
# deploy/prometheus/calor-rules.test.yml` (tests/operations.rs).
groups:
  - name: calor-recording
    rules:
      # Step latency quantiles per domain and phase (wait, solve, transport).
      - record: calor:step_duration_seconds:p50_5m
        expr: histogram_quantile(0.5, sum by (instance, domain, phase, le) (rate(calor_step_duration_seconds_bucket[5m])))
      - record: calor:step_duration_seconds:p99_5m
        expr: histogram_quantile(0.99, sum by (instance, domain, phase, le) (rate(calor_step_duration_seconds_bucket[5m])))
      # Coupling steps per second and coupling iterations per step.
      - record: calor:steps:rate5m
        expr: sum by (instance, domain) (rate(calor_steps_total[5m]))
      - record: calor:coupling_iterations_per_step:5m
        expr: >
          sum by (instance, domain) (rate(calor_coupling_iterations_total[5m]))
          / sum by (instance, domain) (rate(calor_steps_total[5m]))
      # Calls failing, by method: every code but OK.
      - record: calor:rpc_errors:rate5m
        expr: sum by (instance, method, code) (rate(calor_rpcs_total{code!="OK"}[5m]))
  - name: calor-alerts
    rules:
      # The energy balance since t = 0 far beyond round-off (the seed cube
      # in f32 ends at 1.4e-8, coupled f64 runs near 1e-13): heat is being
      # lost or made, a model or coupling error worth stopping for.
      - alert: CalorEnergyBalanceDrift
        expr: calor_energy_balance_error_ratio > 1e-4
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "Calor domain {{ $labels.domain }}: energy balance error {{ $value }}"
          description: "The relative energy balance error since t = 0 has been above 1e-4 for 5 minutes."
      # A step call has been in flight for 10 minutes with no step answered
      # on its domain: a solver that does not return, or a collective step
      # whose other parts never came (--part-wait bounds that wait).
      - alert: CalorStepStuck
        expr: >
          max by (instance, domain) (max_over_time(calor_steps_in_flight[10m])) > 0
          and on (instance, domain) (increase(calor_steps_total[10m]) == 0)
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "Calor domain {{ $labels.domain }}: a step has not been answered for 10 minutes"
      # A tentative step left pending for 15 minutes: the flow code that
      # sent it neither committed nor rolled back (hung or gone).
      - alert: CalorTentativeStepAbandoned
        expr: calor_pending_steps == 1
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "Calor domain {{ $labels.domain }}: a tentative step has waited 15 minutes for commit or rollback"
      - alert: CalorDaemonDown
        expr: up{job="calor"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "Calor daemon {{ $labels.instance }} does not answer its metrics scrape"
