# Prometheus scraping milltwind (docs/daemon.md "Prometheus metrics").
# Copy to /etc/prometheus/prometheus.yml (or merge the job and rule_files into yours) and
# put milltwin.rules.yml beside it. One target per daemon: with the template unit
# milltwind@MILL.service each mill's daemon listens on its own port (http.listen).
global:
  scrape_interval: 5s        # the live gauges change every second; 5 s keeps a 1 h panel at 720 points
  evaluation_interval: 15s

rule_files:
  - milltwin.rules.yml

scrape_configs:
  - job_name: milltwind
    metrics_path: /metrics
    scrape_timeout: 4s
    static_configs:
      - targets: ["127.0.0.1:8080"]
    # several mills on one host: one target each, e.g.
    #   - targets: ["127.0.0.1:8081"]
    # milltwind labels its own series with `mill` (batch.mill in its config).
