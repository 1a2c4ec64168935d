"""A real, throw-away PostgreSQL server for the deploy tests (the Python twin of
db/postgres_test_util.h): initdb into a temporary directory, listen on 127.0.0.1 on a free port
(unix socket in the same directory), trust authentication for user "postgres", stopped
(immediate) and removed by stop(). initdb refuses root, so as root the server's commands run as
the "postgres" system user (runuser). Queries go through psql (postgresql-client-15).
find_postgres() is None when the binaries are absent: callers skip (exit 77) saying so."""
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile


def find_postgres():
    """The newest /usr/lib/postgresql/*/bin holding initdb and pg_ctl ($GEOLOC_PG_BIN first)."""
    env = os.environ.get("GEOLOC_PG_BIN")
    if env:
        return env if os.path.exists(os.path.join(env, "initdb")) else None
    found = [d for d in glob.glob("/usr/lib/postgresql/*/bin")
             if os.path.exists(os.path.join(d, "initdb")) and os.path.exists(os.path.join(d, "pg_ctl"))]
    found.sort(key=lambda d: int(d.split("/")[-2]) if d.split("/")[-2].isdigit() else 0)
    return found[-1] if found else None


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresServer:
    def __init__(self, bin_dir, fsync=True):
        self.bin = bin_dir
        self.dir = tempfile.mkdtemp(prefix="geoloc_pg.")
        self.port = _free_port()
        self.as_user = []
        if os.geteuid() == 0:
            pw = pwd.getpwnam("postgres")  # KeyError: no postgres user (package not installed)
            os.chown(self.dir, pw.pw_uid, pw.pw_gid)
            self.as_user = ["runuser", "-u", "postgres", "--"]
        self.data = os.path.join(self.dir, "data")
        self.started = False
        init = subprocess.run(self.as_user + [os.path.join(self.bin, "initdb"), "-D", self.data,
                                              "-A", "trust", "-U", "postgres", "-E", "UTF8",
                                              "--locale=C", "--no-sync"],
                              capture_output=True, text=True)
        if init.returncode != 0:
            raise RuntimeError("initdb failed: " + init.stderr[-1500:])
        opts = ("-c listen_addresses=127.0.0.1 -p %d -k %s -c fsync=%s -c max_connections=200 "
                "-c shared_buffers=32MB" % (self.port, self.dir, "on" if fsync else "off"))
        start = subprocess.run(self.as_user + [os.path.join(self.bin, "pg_ctl"), "-D", self.data,
                                               "-l", os.path.join(self.dir, "server.log"), "-w",
                                               "-t", "30", "-o", opts, "start"],
                               capture_output=True, text=True)
        if start.returncode != 0:
            log = os.path.join(self.dir, "server.log")
            raise RuntimeError("pg_ctl start failed: %s %s" % (
                start.stderr[-800:], open(log).read()[-1500:] if os.path.exists(log) else ""))
        self.started = True

    def url(self, db):
        return "postgresql://postgres@127.0.0.1:%d/%s" % (self.port, db)

    def psql(self, db, sql):
        """Rows of `sql` as lists of strings (tab-separated psql -At output)."""
        p = subprocess.run(["psql", "-X", "-At", "-F", "\t", "-v", "ON_ERROR_STOP=1",
                            "-h", "127.0.0.1", "-p", str(self.port), "-U", "postgres", "-d", db,
                            "-c", sql], capture_output=True, text=True, timeout=60)
        if p.returncode != 0:
            raise RuntimeError("psql: %s" % p.stderr[-1000:])
        return [line.split("\t") for line in p.stdout.splitlines() if line]

    def create_database(self, db):
        self.psql("postgres", "CREATE DATABASE %s" % db)

    def stop(self):
        if self.started:
            subprocess.run(self.as_user + [os.path.join(self.bin, "pg_ctl"), "-D", self.data,
                                           "-m", "immediate", "-w", "stop"],
                           capture_output=True, text=True)
            self.started = False
        shutil.rmtree(self.dir, ignore_errors=True)


class PostgresStore:
    """What the replicas share: one database of a PostgresServer, queried like the SQLite store
    (nginx_harness.store_keyframes / last_seqs take either)."""

    def __init__(self, server, db):
        self.server = server
        self.db = db
        self.url = server.url(db)

    def query(self, sql):
        return self.server.psql(self.db, sql)
