# promtool test rules: the shipped alerts fire on the series they are written for.
rule_files:
  - ../../../examples/prometheus/fleetlight-alerts.yml
evaluation_interval: 5s
tests:
  - interval: 5s
    input_series:
      - series: 'fleetlight_ready{job="fleetlight",instance="a"}'
        values: '1 1 0 0 0 0 0'
      - series: 'fleetlight_robots{job="fleetlight",instance="a",state="disobeying"}'
        values: '0 0 0 1 1 1 1'
      - series: 'fleetlight_commands_refused_total{job="fleetlight",instance="a",transport="vda5050"}'
        values: '0 0 0 0 1 1 1'
      - series: 'up{job="fleetlight",instance="a"}'
        values: '1 1 1 1 1 1 1'
    alert_rule_test:
      - eval_time: 10s
        alertname: FleetlightNotReady
        exp_alerts: []
      - eval_time: 30s
        alertname: FleetlightNotReady
        exp_alerts:
          - exp_labels: {severity: critical, job: fleetlight, instance: a}
            exp_annotations:
              summary: "fleetlight serve on a is not ready"
              description: "Its broker or router is away, or its loop has stopped updating: see /readyz for the reason."
      - eval_time: 30s
        alertname: FleetlightRobotsDisobeying
        exp_alerts:
          - exp_labels: {severity: critical, job: fleetlight, instance: a, state: disobeying}
            exp_annotations:
              summary: "1 robot(s) not obeying their STOP on a"
              description: "The robots in conflict with them are held; find them in the log (NOT OBEYING STOP)."
      - eval_time: 30s
        alertname: FleetlightCommandsRefused
        exp_alerts:
          - exp_labels: {severity: warning, job: fleetlight, instance: a, transport: vda5050}
            exp_annotations:
              summary: "robots refused 1 STOP command(s) in 5 minutes (vda5050)"
              description: "A refused STOP is logged as STOP REFUSED naming the robot and its error."
      - eval_time: 30s
        alertname: FleetlightDown
        exp_alerts: []
  - interval: 1m
    input_series:
      # 100 reports a minute, all in the (0.05, 0.075] s bucket: p99 about 75 ms
      - series: 'fleetlight_report_latency_seconds_bucket{job="fleetlight",instance="a",le="0.05"}'
        values: '0x10'
      - series: 'fleetlight_report_latency_seconds_bucket{job="fleetlight",instance="a",le="0.075"}'
        values: '0+100x10'
      - series: 'fleetlight_report_latency_seconds_bucket{job="fleetlight",instance="a",le="+Inf"}'
        values: '0+100x10'
    alert_rule_test:
      - eval_time: 10m
        alertname: FleetlightLatencyP99High
        exp_alerts:
          - exp_labels: {severity: warning, instance: a}
            exp_annotations:
              summary: "report-to-signal latency p99 is 74.75ms on a"
              description: "Over the 50 ms target for 5 minutes: signals reach the robots late."
