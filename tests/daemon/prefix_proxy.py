#!/usr/bin/env python3
"""A reverse proxy that serves UPSTREAM under PREFIX, as nginx's
`location /mill/ { proxy_pass http://127.0.0.1:8080/; }` does: the dashboard
test loads the page through it to show that every URL of the page is relative.

usage: prefix_proxy.py PORT PREFIX UPSTREAM   (PREFIX like /mill/)
Each request line is logged to stderr."""
import http.client
import sys
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

PORT, PREFIX, UPSTREAM = int(sys.argv[1]), sys.argv[2], urllib.parse.urlsplit(sys.argv[3])


class Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def forward(self):
        if not self.path.startswith(PREFIX):
            body = b"not under " + PREFIX.encode() + b"\n"
            self.send_response(404)
            self.send_header("Content-Type", "text/plain")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return
        length = int(self.headers.get("Content-Length") or 0)
        data = self.rfile.read(length) if length else None
        conn = http.client.HTTPConnection(UPSTREAM.hostname, UPSTREAM.port, timeout=10)
        conn.request(self.command, "/" + self.path[len(PREFIX):], body=data)
        r = conn.getresponse()
        body = r.read()
        conn.close()
        self.send_response(r.status)
        self.send_header("Content-Type", r.getheader("Content-Type", "application/octet-stream"))
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    do_GET = forward
    do_POST = forward


ThreadingHTTPServer(("127.0.0.1", PORT), Handler).serve_forever()
