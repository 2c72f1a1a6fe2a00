# Alert rules for milltwind (docs/daemon.md "Prometheus metrics", "Alerts").
# Thresholds are the `> x` and `for:` figures below; change them to suit the plant.
# Tested by ctest (deploy_promtool_*): `promtool check rules` and `promtool test rules`
# with milltwin.rules.test.yml.
groups:
  - name: milltwin
    rules:
      # Prometheus cannot scrape the daemon at all (stopped, crashed, wrong port).
      - alert: MilltwinDaemonDown
        expr: up{job="milltwind"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "milltwind on {{ $labels.instance }} does not answer /metrics"

      # The daemon runs but has lost the drive (Modbus connection down, reconnecting).
      - alert: MilltwinSourceDown
        expr: milltwin_up == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: the drive (source) is not connected"

      # Connected or not, no sample for 30 s: a drive that answers nothing, a stalled
      # peer, or a source that is gone. milltwin_last_sample_timestamp_seconds is 0 before
      # the first sample, hence the daemon's own age. The live gauges (milltwin_speed_rpm,
      # _torque_newton_metres, _power_watts) are absent meanwhile.
      - alert: MilltwinNoSamples
        expr: |
          (time() - milltwin_last_sample_timestamp_seconds) > 30
          and on(instance, job) (time() - process_start_time_seconds) > 30
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: no sample for {{ $value | humanizeDuration }}"

      # More than 5 % of the poll slots skipped over 5 min while connected: the host is
      # too busy or the line too slow for source.period_s; the stream has `missed` gaps.
      - alert: MilltwinMissedPolls
        expr: |
          (
            rate(milltwin_missed_polls_total[5m])
              / (rate(milltwin_polls_total[5m]) + rate(milltwin_missed_polls_total[5m]))
          ) > 0.05
          and on(instance, job) milltwin_up == 1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: over 5 % of the polls missed for 5 min"

      # The twin's dissipated power is beyond twin.tolerance of the measured power: the
      # powder, the coating or the load has changed (docs/science.md §1, §5).
      - alert: MilltwinTwinDiverged
        expr: milltwin_twin_diverged == 1
        labels:
          severity: warning
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: the twin no longer describes the mill"

      # The batch has received its reference milling dose (docs/science.md §2).
      - alert: MilltwinDoseReached
        expr: milltwin_dose_progress_ratio >= 1
        labels:
          severity: info
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: reference dose reached"

      # No burst stored for 45 min (bursts.every_min = 30 plus slack), once the daemon
      # has run that long. milltwin_last_burst_timestamp_seconds is 0 before the first.
      - alert: MilltwinNoBurst
        expr: |
          (time() - milltwin_last_burst_timestamp_seconds) > 45 * 60
          and on(instance, job) (time() - process_start_time_seconds) > 45 * 60
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: no burst stored for 45 min"

      # Commits fail (disk full, I/O error, read-only file system): samples wait in
      # memory, up to stream.queue_samples more, then the oldest are dropped; a stop now
      # loses what is unwritten (docs/daemon.md "Faults and what the daemon does").
      - alert: MilltwinWriterFailing
        expr: milltwin_writer_failing == 1
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: commits to the database fail (disk full?)"

      # Samples were lost: the writer queue overflowed, a failed commit's retry list
      # overflowed, or a stop gave up on unwritten samples.
      - alert: MilltwinSamplesDropped
        expr: increase(milltwin_samples_dropped_total[5m]) > 0
        labels:
          severity: warning
        annotations:
          summary: "milltwind {{ $labels.instance }} {{ $labels.mill }}: samples dropped in the last 5 min"

      # The database file was deleted or replaced while running: commits no longer reach
      # the path; restart milltwind once the file is back in place.
      - alert: MilltwinDbFileGone
        expr: milltwin_db_file_ok == 0
        labels:
          severity: critical
        annotations:
          summary: "milltwind {{ $labels.instance }}: the database file was deleted or replaced while running"
