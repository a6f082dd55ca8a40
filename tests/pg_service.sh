#!/usr/bin/env bash
# A throw-away local PostgreSQL for the two-worker Optuna test (tests/test_search_workers.py).
#   tests/pg_service.sh start   # install (Debian package) if missing, init a cluster in $PINE_PG_DIR, start it
#   tests/pg_service.sh url     # print the URL the test reads from PINE_TEST_POSTGRES_URL
#   tests/pg_service.sh stop    # stop the server and delete its data directory
# Usage from CI:  tests/pg_service.sh start && export PINE_TEST_POSTGRES_URL=$(tests/pg_service.sh url); ...; tests/pg_service.sh stop
# The server listens on 127.0.0.1:$PINE_PG_PORT only, trust auth, database "optuna"; nothing persists.
set -euo pipefail
PORT="${PINE_PG_PORT:-55432}"
DIR="${PINE_PG_DIR:-/tmp/pine-pg-$PORT}"
DB=optuna
USER_NAME=postgres

bindir() {
  local d
  for d in /usr/lib/postgresql/*/bin; do [ -x "$d/pg_ctl" ] && { echo "$d"; return 0; }; done
  command -v pg_ctl >/dev/null 2>&1 && { dirname "$(command -v pg_ctl)"; return 0; }
  return 1
}

as_pg() {  # the server refuses to run as root
  if [ "$(id -u)" = 0 ]; then su "$USER_NAME" -s /bin/sh -c "$*"; else sh -c "$*"; fi
}

case "${1:-}" in
  start)
    if ! BIN="$(bindir)"; then
      export DEBIAN_FRONTEND=noninteractive
      apt-get install -y postgresql >/dev/null || { apt-get update >/dev/null && apt-get install -y postgresql >/dev/null; }
      BIN="$(bindir)"
    fi
    if [ "$(id -u)" != 0 ]; then USER_NAME="$(id -un)"; fi
    if [ -f "$DIR/postmaster.pid" ] && as_pg "'$BIN/pg_ctl' -D '$DIR' status" >/dev/null 2>&1; then
      echo "postgres already running in $DIR"; exit 0
    fi
    rm -rf "$DIR"; mkdir -p "$DIR"
    [ "$(id -u)" = 0 ] && chown "$USER_NAME" "$DIR"
    as_pg "'$BIN/initdb' -D '$DIR' -U '$USER_NAME' --auth=trust -E UTF8 >'$DIR.initdb.log' 2>&1" || { cat "$DIR.initdb.log"; exit 1; }
    as_pg "'$BIN/pg_ctl' -D '$DIR' -l '$DIR/server.log' -w -t 30 -o \"-c listen_addresses=127.0.0.1 -p $PORT -k '$DIR' -c fsync=off -c max_connections=50\" start" >/dev/null
    as_pg "'$BIN/createdb' -h 127.0.0.1 -p $PORT -U '$USER_NAME' $DB"
    echo "postgres running: $("$0" url)"
    ;;
  url)
    [ "$(id -u)" != 0 ] && USER_NAME="$(id -un)"
    echo "postgresql://$USER_NAME@127.0.0.1:$PORT/$DB"
    ;;
  stop)
    if BIN="$(bindir)" && [ -d "$DIR" ]; then
      as_pg "'$BIN/pg_ctl' -D '$DIR' -m fast -w stop" >/dev/null 2>&1 || true
    fi
    rm -rf "$DIR" "$DIR.initdb.log"
    echo "postgres stopped"
    ;;
  *)
    echo "usage: $0 start|url|stop" >&2; exit 2 ;;
esac
