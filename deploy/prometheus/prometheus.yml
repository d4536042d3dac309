# A Prometheus scrape configuration for one Calor daemon started with
# `calor serve --metrics 127.0.0.1:9464` (the systemd unit's address).
global:
  scrape_interval: 15s
  evaluation_interval: 15s
rule_files:
  - calor-rules.yml
scrape_configs:
  - job_name: calor
    static_configs:
      - targets: ["127.0.0.1:9464"]
