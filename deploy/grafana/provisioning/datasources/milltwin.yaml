# Grafana data sources for milltwin (docs/dashboard.md "Grafana"). Copy to
# /etc/grafana/provisioning/datasources/ and restart Grafana. The dashboard in
# ../../dashboards/milltwin.json refers to these two by their uid.
apiVersion: 1
datasources:
  # The SQLite store milltwind writes. Needs the community plugin:
  #   grafana-cli plugins install frser-sqlite-datasource
  # Read-only: the plugin opens "<pathPrefix><path>?<pathOptions>". Access: put the
  # grafana user in the group milltwin (`adduser grafana milltwin`): the store is 0640
  # in a 0750 folder; it reads while the daemon runs (docs/dashboard.md "Letting Grafana
  # read the store"). Several mills: one data source per milltwind@<mill> instance,
  # named "milltwin store <mill>", path /var/lib/milltwin/<mill>/milltwin.db; the
  # dashboard's `store` variable lists every "milltwin store…" source.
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
