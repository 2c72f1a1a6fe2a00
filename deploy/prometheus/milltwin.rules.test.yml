# Unit tests of milltwin.rules.yml: `promtool test rules milltwin.rules.test.yml`
# (ctest: deploy_promtool_test_rules). Times are minutes from 0 (the Unix epoch).
rule_files:
  - milltwin.rules.yml
evaluation_interval: 1m

tests:
  # The daemon stops answering at 2 min; the alert pends, then fires after `for: 1m`.
  - interval: 1m
    input_series:
      - series: 'up{job="milltwind", instance="127.0.0.1:8080"}'
        values: '1 1 0 0 0 0'
    alert_rule_test:
      - eval_time: 1m
        alertname: MilltwinDaemonDown
        exp_alerts: []
      - eval_time: 2m
        alertname: MilltwinDaemonDown
        exp_alerts: []
      - eval_time: 4m
        alertname: MilltwinDaemonDown
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080"}
            exp_annotations:
              summary: "milltwind on 127.0.0.1:8080 does not answer /metrics"

  # The drive drops at 3 min and comes back at 6 min.
  - interval: 1m
    input_series:
      - series: 'milltwin_up{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '1 1 1 0 0 0 1 1'
    alert_rule_test:
      - eval_time: 3m
        alertname: MilltwinSourceDown
        exp_alerts: []
      - eval_time: 5m
        alertname: MilltwinSourceDown
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: the drive (source) is not connected"
      - eval_time: 7m
        alertname: MilltwinSourceDown
        exp_alerts: []

  # Samples until 3 min (the last one's time follows the clock), then none: the alert
  # pends from 3.5 min, fires after `for: 1m`. A daemon started at 9 min that has no
  # sample yet (timestamp 0) is quiet for its first 30 s.
  - interval: 1m
    input_series:
      - series: 'milltwin_last_sample_timestamp_seconds{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0 60 120 180 180 180 180 180'
      - series: 'process_start_time_seconds{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0x7'
      - series: 'milltwin_last_sample_timestamp_seconds{job="milltwind", instance="b:8080"}'
        values: '0x10'
      - series: 'process_start_time_seconds{job="milltwind", instance="b:8080"}'
        values: '540x10'
    alert_rule_test:
      - eval_time: 3m
        alertname: MilltwinNoSamples
        exp_alerts: []
      - eval_time: 4m
        alertname: MilltwinNoSamples
        exp_alerts: []
      - eval_time: 6m
        alertname: MilltwinNoSamples
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: no sample for 3m 0s"
      - eval_time: 9m
        alertname: MilltwinNoSamples
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: no sample for 6m 0s"

  # 1 kHz polling; from 10 min on, 6000 of every 66 000 slots a minute are missed (9 %).
  - interval: 1m
    input_series:
      - series: 'milltwin_polls_total{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0+60000x30'
      - series: 'milltwin_missed_polls_total{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0x10 6000+6000x20'
      - series: 'milltwin_up{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '1x30'
    alert_rule_test:
      - eval_time: 10m
        alertname: MilltwinMissedPolls
        exp_alerts: []
      - eval_time: 13m
        alertname: MilltwinMissedPolls
        exp_alerts: []
      - eval_time: 25m
        alertname: MilltwinMissedPolls
        exp_alerts:
          - exp_labels: {severity: warning, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: over 5 % of the polls missed for 5 min"

  # 2 % missed is below the threshold; and slots missed while disconnected are the
  # source-down alert's business, not this one's.
  - interval: 1m
    input_series:
      - series: 'milltwin_polls_total{job="milltwind", instance="a:8080"}'
        values: '0+60000x30'
      - series: 'milltwin_missed_polls_total{job="milltwind", instance="a:8080"}'
        values: '0+1200x30'
      - series: 'milltwin_up{job="milltwind", instance="a:8080"}'
        values: '1x30'
      - series: 'milltwin_polls_total{job="milltwind", instance="b:8080"}'
        values: '0x30'
      - series: 'milltwin_missed_polls_total{job="milltwind", instance="b:8080"}'
        values: '0+60000x30'
      - series: 'milltwin_up{job="milltwind", instance="b:8080"}'
        values: '0x30'
    alert_rule_test:
      - eval_time: 25m
        alertname: MilltwinMissedPolls
        exp_alerts: []

  # The twin diverges at 2 min; the dose passes its reference at 3 min.
  - interval: 1m
    input_series:
      - series: 'milltwin_twin_diverged{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0 0 1 1'
      - series: 'milltwin_dose_progress_ratio{job="milltwind", instance="127.0.0.1:8080", mill="01HD"}'
        values: '0.4 0.7 0.99 1.0 1.2'
    alert_rule_test:
      - eval_time: 1m
        alertname: MilltwinTwinDiverged
        exp_alerts: []
      - eval_time: 3m
        alertname: MilltwinTwinDiverged
        exp_alerts:
          - exp_labels: {severity: warning, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: the twin no longer describes the mill"
      - eval_time: 2m
        alertname: MilltwinDoseReached
        exp_alerts: []
      - eval_time: 3m
        alertname: MilltwinDoseReached
        exp_alerts:
          - exp_labels: {severity: info, job: milltwind, instance: "127.0.0.1:8080", mill: "01HD"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 01HD: reference dose reached"

  # Started at 0, one burst ending at 60 s, then none: over 45 min from 46 min on,
  # firing after `for: 5m`. A second daemon stores a burst every 30 min: never.
  - interval: 1m
    input_series:
      - series: 'milltwin_last_burst_timestamp_seconds{job="milltwind", instance="a:8080"}'
        values: '0 60x70'
      - series: 'process_start_time_seconds{job="milltwind", instance="a:8080"}'
        values: '0x70'
      - series: 'milltwin_last_burst_timestamp_seconds{job="milltwind", instance="b:8080"}'
        values: '0 60x29 1860x30 3660x10'
      - series: 'process_start_time_seconds{job="milltwind", instance="b:8080"}'
        values: '0x70'
    alert_rule_test:
      - eval_time: 44m
        alertname: MilltwinNoBurst
        exp_alerts: []
      - eval_time: 49m
        alertname: MilltwinNoBurst
        exp_alerts: []
      - eval_time: 55m
        alertname: MilltwinNoBurst
        exp_alerts:
          - exp_labels: {severity: warning, job: milltwind, instance: "a:8080"}
            exp_annotations:
              summary: "milltwind a:8080 : no burst stored for 45 min"

  # A daemon that has run for only 10 min has not missed a burst yet.
  - interval: 1m
    input_series:
      - series: 'milltwin_last_burst_timestamp_seconds{job="milltwind", instance="c:8080"}'
        values: '0x70'
      - series: 'process_start_time_seconds{job="milltwind", instance="c:8080"}'
        values: '3000x70'
    alert_rule_test:
      - eval_time: 60m
        alertname: MilltwinNoBurst
        exp_alerts: []

  # Commits fail from 2 min to 5 min: pending for `for: 1m`, firing at 4 min, gone at 6.
  - interval: 1m
    input_series:
      - series: 'milltwin_writer_failing{job="milltwind", instance="127.0.0.1:8080"}'
        values: '0 0 1 1 1 1 0 0'
    alert_rule_test:
      - eval_time: 2m
        alertname: MilltwinWriterFailing
        exp_alerts: []
      - eval_time: 4m
        alertname: MilltwinWriterFailing
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 : commits to the database fail (disk full?)"
      - eval_time: 6m
        alertname: MilltwinWriterFailing
        exp_alerts: []

  # 300 samples dropped at 3 min, none after: fires at once, quiet 5 min later.
  - interval: 1m
    input_series:
      - series: 'milltwin_samples_dropped_total{job="milltwind", instance="127.0.0.1:8080"}'
        values: '0 0 0 300 300 300 300 300 300 300 300 300'
    alert_rule_test:
      - eval_time: 2m
        alertname: MilltwinSamplesDropped
        exp_alerts: []
      - eval_time: 3m
        alertname: MilltwinSamplesDropped
        exp_alerts:
          - exp_labels: {severity: warning, job: milltwind, instance: "127.0.0.1:8080"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080 : samples dropped in the last 5 min"
      - eval_time: 10m
        alertname: MilltwinSamplesDropped
        exp_alerts: []

  # The database file is deleted at 2 min.
  - interval: 1m
    input_series:
      - series: 'milltwin_db_file_ok{job="milltwind", instance="127.0.0.1:8080"}'
        values: '1 1 0 0'
    alert_rule_test:
      - eval_time: 1m
        alertname: MilltwinDbFileGone
        exp_alerts: []
      - eval_time: 2m
        alertname: MilltwinDbFileGone
        exp_alerts:
          - exp_labels: {severity: critical, job: milltwind, instance: "127.0.0.1:8080"}
            exp_annotations:
              summary: "milltwind 127.0.0.1:8080: the database file was deleted or replaced while running"
