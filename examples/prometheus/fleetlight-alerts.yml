# Alerts on fleetlight serve's metrics (promtool check rules fleetlight-alerts.yml).
groups:
  - name: fleetlight
    rules:
      - alert: FleetlightDown
        expr: up{job="fleetlight"} == 0
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "fleetlight serve on {{ $labels.instance }} does not answer scrapes"
          description: "Every robot it coordinates stops (their signals time out) until it is back."

      - alert: FleetlightNotReady
        expr: fleetlight_ready == 0
        for: 15s
        labels:
          severity: critical
        annotations:
          summary: "fleetlight serve on {{ $labels.instance }} is not ready"
          description: "Its broker or router is away, or its loop has stopped updating: see /readyz for the reason."

      - alert: FleetlightLatencyP99High
        # the VDA 5050 target (issue 18: 50 ms at 10 Hz); over ROS 2 the target is 10 ms
        expr: |
          histogram_quantile(0.99,
            sum by (instance, le) (rate(fleetlight_report_latency_seconds_bucket[5m]))
          ) > 0.050
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "report-to-signal latency p99 is {{ $value | humanizeDuration }} on {{ $labels.instance }}"
          description: "Over the 50 ms target for 5 minutes: signals reach the robots late."

      - alert: FleetlightRobotsDisobeying
        expr: fleetlight_robots{state="disobeying"} > 0
        for: 10s
        labels:
          severity: critical
        annotations:
          summary: "{{ $value }} robot(s) not obeying their STOP on {{ $labels.instance }}"
          description: "The robots in conflict with them are held; find them in the log (NOT OBEYING STOP)."

      - alert: FleetlightCommandsRefused
        expr: increase(fleetlight_commands_refused_total[5m]) > 0
        labels:
          severity: warning
        annotations:
          summary: "robots refused {{ $value }} STOP command(s) in 5 minutes ({{ $labels.transport }})"
          description: "A refused STOP is logged as STOP REFUSED naming the robot and its error."
