# Prometheus scraping fleetlight serve (its /metrics on 127.0.0.1:9464 by default).
#   prometheus --config.file=prometheus.yml
global:
  scrape_interval: 5s       # the status line's period: a STOP pulse shows in the counters
  evaluation_interval: 5s

rule_files:
  - fleetlight-alerts.yml

scrape_configs:
  - job_name: fleetlight
    metrics_path: /metrics
    static_configs:
      - targets: ["127.0.0.1:9464"]
