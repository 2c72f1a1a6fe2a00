# Grafana data sources for milltwin (docs/dashboard.md "Grafana"). Copy to
# /etc/grafana/provisioning/datasources/ and restart Grafana. The dashboard in
# ../../dashboards/milltwin.json refers to these two by their uid.
apiVersion: 1
datasources:
  # The SQLite store milltwind writes. Needs the community plugin:
  #   grafana-cli plugins install frser-sqlite-datasource
  # Read-only: the plugin opens "<pathPrefix><path>?<pathOptions>". The Grafana user
  # needs read access to the file and write access to its folder (WAL: the -shm file).
  - name: milltwin store
    uid: milltwin-sqlite
    type: frser-sqlite-datasource
    access: proxy
    isDefault: true
    editable: true
    jsonData:
      path: /var/lib/milltwin/milltwin.db
      pathPrefix: "file:"
      pathOptions: "mode=ro"
  # Prometheus scraping milltwind's /metrics (deploy/prometheus/).
  - name: milltwin Prometheus
    uid: milltwin-prometheus
    type: prometheus
    access: proxy
    url: http://127.0.0.1:9090
    editable: true
    jsonData:
      timeInterval: 5s
