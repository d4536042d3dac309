# Unit tests of calor-rules.yml: `promtool test rules calor-rules.test.yml`.
rule_files:
  - calor-rules.yml
evaluation_interval: 1m
tests:
  # Drift: 1e-6 is quiet, 1e-3 held for 5 minutes fires.
  - interval: 1m
    input_series:
      - series: 'calor_energy_balance_error_ratio{instance="a",job="calor",domain="quiet"}'
        values: '1e-6x20'
      - series: 'calor_energy_balance_error_ratio{instance="a",job="calor",domain="leaky"}'
        values: '1e-6x4 1e-3x15'
    alert_rule_test:
      - eval_time: 7m
        alertname: CalorEnergyBalanceDrift
        exp_alerts: []
      - eval_time: 12m
        alertname: CalorEnergyBalanceDrift
        exp_alerts:
          - exp_labels: {severity: warning, instance: a, job: calor, domain: leaky}
            exp_annotations:
              summary: "Calor domain leaky: energy balance error 0.001"
              description: "The relative energy balance error since t = 0 has been above 1e-4 for 5 minutes."
  # Stuck: a step in flight with no steps answered fires; one in flight
  # while steps are answered does not.
  - interval: 1m
    input_series:
      - series: 'calor_steps_in_flight{instance="a",job="calor",domain="hung"}'
        values: '1x30'
      - series: 'calor_steps_total{instance="a",job="calor",domain="hung"}'
        values: '5x30'
      - series: 'calor_steps_in_flight{instance="a",job="calor",domain="busy"}'
        values: '1x30'
      - series: 'calor_steps_total{instance="a",job="calor",domain="busy"}'
        values: '0+10x30'
    alert_rule_test:
      - eval_time: 15m
        alertname: CalorStepStuck
        exp_alerts:
          - exp_labels: {severity: critical, instance: a, domain: hung}
            exp_annotations:
              summary: "Calor domain hung: a step has not been answered for 10 minutes"
  # The recorded quantile of a histogram whose every step took 0.25 s to 0.75 s.
  - interval: 1m
    input_series:
      - series: 'calor_step_duration_seconds_bucket{instance="a",domain="d",phase="solve",le="0.25"}'
        values: '0+0x10'
      - series: 'calor_step_duration_seconds_bucket{instance="a",domain="d",phase="solve",le="0.75"}'
        values: '0+60x10'
      - series: 'calor_step_duration_seconds_bucket{instance="a",domain="d",phase="solve",le="+Inf"}'
        values: '0+60x10'
    promql_expr_test:
      - expr: calor:step_duration_seconds:p50_5m
        eval_time: 10m
        exp_samples:
          - labels: 'calor:step_duration_seconds:p50_5m{instance="a",domain="d",phase="solve"}'
            value: 0.5
