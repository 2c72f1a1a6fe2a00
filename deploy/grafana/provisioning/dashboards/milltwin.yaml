# Loads the milltwin dashboard from files. Copy to /etc/grafana/provisioning/dashboards/.
# `path`: where the milltwin package installs deploy/grafana/dashboards/; from a source
# checkout, copy milltwin.json there or point `path` at the checkout's folder.
apiVersion: 1
providers:
  - name: milltwin
    folder: milltwin
    type: file
    disableDeletion: false
    allowUiUpdates: true
    updateIntervalSeconds: 60
    options:
      path: /usr/share/milltwin/grafana/dashboards
