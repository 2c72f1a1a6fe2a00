#!/usr/bin/env python3
"""A real Prometheus scrapes a real milltwind fed by `milltwin simulate`, all on loopback.

Usage: prometheus_scrape.py BIN_DIR SOURCE_DIR
Starts the simulator, the daemon (with a `mill` label) and Debian's prometheus on free
ports with a temporary config (the shipped alert rules loaded) and storage folder, then
asks Prometheus's HTTP API for `up`, a milltwin metric and the rules' health; also lints
the exposition with `promtool check metrics`. Exit 0 pass, 1 fail, 77 skip (no prometheus).
"""
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

SKIP = 77


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url, timeout=3):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read().decode()


def eventually(pred, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        try:
            last = pred()
            if last:
                return last
        except Exception as e:  # not up yet
            last = e
        time.sleep(0.25)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what} (last: {last!r})")


def main():
    bin_dir, src_dir = sys.argv[1], sys.argv[2]
    prometheus, promtool = shutil.which("prometheus"), shutil.which("promtool")
    if not prometheus or not promtool:
        print("SKIP: prometheus/promtool not installed (scripts/deps.sh installs package prometheus)")
        return SKIP
    rules = os.path.join(src_dir, "deploy", "prometheus", "milltwin.rules.yml")
    csv = os.path.join(src_dir, "data", "bursts", "almgo-400rpm", "almgo_400rpm_t1.00h.csv")
    tmp = tempfile.mkdtemp(prefix="milltwin-prom-")
    procs = []

    def start(argv, log):
        p = subprocess.Popen(argv, stdout=open(os.path.join(tmp, log), "w"), stderr=subprocess.STDOUT)
        procs.append(p)
        return p

    try:
        modbus, http, prom = free_port(), free_port(), free_port()
        start([os.path.join(bin_dir, "milltwin"), "simulate", "--modbus-tcp", f"127.0.0.1:{modbus}", "--from", csv],
              "simulate.log")
        with open(os.path.join(tmp, "milltwind.toml"), "w") as f:
            f.write('[batch]\nname = "prom"\nmill = "test \\"mill\\" 01HD"\npowder_mass_g = 50\n'
                    '[dose]\nreference_Wh_per_g = 0.5\n[bursts]\nduration_s = 2\n')
        daemon = start([os.path.join(bin_dir, "milltwind"), "--config", os.path.join(tmp, "milltwind.toml"),
                        "--source", f"modbus-tcp://127.0.0.1:{modbus}", "--db", os.path.join(tmp, "live.db"),
                        "--http", f"127.0.0.1:{http}"], "milltwind.log")
        metrics_url = f"http://127.0.0.1:{http}/metrics"
        eventually(lambda: "milltwin_bursts_stored_total" in get(metrics_url) and
                   'milltwin_bursts_stored_total{mill="test \\"mill\\" 01HD"} 1' in get(metrics_url),
                   60, "the daemon's first burst")

        # The exposition itself: Prometheus's own linter (naming, units, _total, histogram).
        text = get(metrics_url)
        lint = subprocess.run([promtool, "check", "metrics"], input=text, capture_output=True, text=True)
        if lint.returncode != 0 or lint.stdout.strip() or lint.stderr.strip():
            print("promtool check metrics:\n" + lint.stdout + lint.stderr)
            return 1

        cfg = os.path.join(tmp, "prometheus.yml")
        with open(cfg, "w") as f:
            f.write("global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\n"
                    f"rule_files:\n  - {rules}\n"
                    "scrape_configs:\n  - job_name: milltwind\n"
                    f"    static_configs:\n      - targets: ['127.0.0.1:{http}']\n")
        start([prometheus, f"--config.file={cfg}", f"--storage.tsdb.path={os.path.join(tmp, 'data')}",
               f"--web.listen-address=127.0.0.1:{prom}"], "prometheus.log")
        api = f"http://127.0.0.1:{prom}/api/v1/"

        def query(expr):
            r = json.loads(get(api + "query?" + urllib.parse.urlencode({"query": expr})))
            assert r["status"] == "success", r
            return r["data"]["result"]

        up = eventually(lambda: query('up{job="milltwind"} == 1'), 60, "up == 1 for the milltwind target")
        print("up:", up)
        samples = eventually(lambda: [s for s in query('milltwin_samples_total{mill="test \\"mill\\" 01HD"}')
                                      if float(s["value"][1]) > 0], 30, "milltwin_samples_total > 0")
        print("milltwin_samples_total:", samples)
        info = query("milltwin_build_info")
        assert info and info[0]["metric"].get("version"), info
        jitter = eventually(lambda: query('histogram_quantile(0.99, milltwin_poll_jitter_seconds_bucket)'), 30,
                            "the jitter histogram's p99")
        print("p99 jitter:", jitter)
        assert 0 <= float(jitter[0]["value"][1]) < 1, jitter
        energy = eventually(lambda: [s for s in query("milltwin_energy_joules_total") if float(s["value"][1]) > 0],
                            30, "milltwin_energy_joules_total > 0")
        print("energy:", energy)
        rules_state = json.loads(get(api + "rules"))["data"]["groups"]
        names = sorted(r["name"] for g in rules_state for r in g["rules"])
        bad = [r for g in rules_state for r in g["rules"] if r.get("health") not in ("ok", "unknown")]
        print("rules:", names)
        assert len(names) == 10 and "MilltwinNoSamples" in names and "MilltwinWriterFailing" in names and not bad, \
            (names, bad)
        # The alert rules evaluate against the scraped series without error.
        eventually(lambda: all(r.get("health") == "ok"
                               for g in json.loads(get(api + "rules"))["data"]["groups"] for r in g["rules"]),
                   30, "every rule evaluated (health ok)")
        # The Grafana dashboard's "Now" queries, as Grafana sends them ($mill = this daemon's
        # label): values while acquiring; once the drive's stream stops, no value at all
        # (the live gauges leave the exposition, Prometheus marks them stale), the rate 0,
        # and the last sample's age growing.
        dash = json.load(open(os.path.join(src_dir, "deploy", "grafana", "dashboards", "milltwin.json")))
        now = {p["title"]: p["targets"][0]["expr"].replace("$mill", 'test \\"mill\\" 01HD')
               for p in dash["panels"] if p.get("type") == "stat" and p.get("datasource", {}).get("type") == "prometheus"}
        live = [now[t] for t in ("Speed", "Torque", "Power")]
        for e in live:
            eventually(lambda: query(e), 15, f"{e} while acquiring")
        procs[0].kill()  # the simulator: the drive's stream stops
        procs[0].wait()
        for e in live:
            eventually(lambda: query(e) == [] or None, 20, f"{e} absent once the source is gone")
        eventually(lambda: [r for r in query('milltwin_poll_rate_hertz{mill=~"test \\"mill\\" 01HD"}')
                            if float(r["value"][1]) == 0], 20, "milltwin_poll_rate_hertz 0")
        age1 = float(eventually(lambda: query(now["Last sample"]), 10, "the last sample's age")[0]["value"][1])
        time.sleep(2)
        age2 = float(query(now["Last sample"])[0]["value"][1])
        print(f"after the source stopped: {', '.join(live)} absent; last sample {age1:.1f} s, then {age2:.1f} s ago")
        assert age2 > age1 + 1, (age1, age2)
        assert daemon.poll() is None, "the daemon exited"
        print("PASS")
        return 0
    except AssertionError as e:
        print("FAIL:", e)
        for log in ("simulate.log", "milltwind.log", "prometheus.log"):
            p = os.path.join(tmp, log)
            if os.path.exists(p):
                print(f"--- {log} (tail)\n" + "".join(open(p).readlines()[-20:]))
        return 1
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
