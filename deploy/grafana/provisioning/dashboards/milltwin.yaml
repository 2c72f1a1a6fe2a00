# Loads the milltwin dashboard from files. Copy to /etc/grafana/provisioning/dashboards/
# and put deploy/grafana/dashboards/milltwin.json in the folder named by `path`.
apiVersion: 1
providers:
  - name: milltwin
    folder: milltwin
    type: file
    disableDeletion: false
    allowUiUpdates: true
    updateIntervalSeconds: 60
    options:
      path: /var/lib/grafana/dashboards/milltwin
