#!/bin/sh
# Install robot-app as a systemd service (see systemd/README.md). Run as root, from any
# directory: `make install` or `sh systemd/install.sh`.
#
#   DESTDIR   staging root, prepended to every path written (default: empty = this system)
#   PREFIX    where the program lives (default: /opt/robot-app; the venv is $PREFIX/venv)
#   PYTHON    the interpreter that makes the venv (default: python3)
#   --no-venv install only the files (unit, udev rules, sysusers entry, config)
#
# Writes $DESTDIR$PREFIX/venv (the checkout pip-installed into it),
# $DESTDIR/etc/robot-app/robot.toml (only if absent: an operator's config is never
# replaced), $DESTDIR/etc/systemd/system/robot-app.service,
# $DESTDIR/etc/udev/rules.d/99-robot-app.rules and
# $DESTDIR/usr/lib/sysusers.d/robot-app.conf. With DESTDIR empty on a system running
# systemd it then creates the user, reloads udev and systemd, and says how to start.
set -eu

DESTDIR=${DESTDIR:-}
PREFIX=${PREFIX:-/opt/robot-app}
PYTHON=${PYTHON:-python3}
venv=yes

usage() {
    sed -n '2,15s/^# \{0,1\}//p' "$0"
}

for arg in "$@"; do
    case $arg in
        --no-venv) venv=no ;;
        -h|--help) usage; exit 0 ;;
        *) echo "install.sh: unknown argument: $arg (try --help)" >&2; exit 2 ;;
    esac
done

PREFIX=${PREFIX%/}
case $PREFIX in
    # | & and \ would need escaping in the sed that writes PREFIX into the unit
    *'|'*|*'&'*|*'\'*) echo "install.sh: PREFIX must not contain | & or \\: '$PREFIX'" >&2; exit 2 ;;
    /?*) ;;
    *) echo "install.sh: PREFIX must be an absolute path, not '$PREFIX'" >&2; exit 2 ;;
esac

src=$(cd "$(dirname "$0")/.." && pwd)

if [ -z "$DESTDIR" ] && [ "$(id -u)" -ne 0 ]; then
    echo "install.sh: installing into the system needs root (sudo make install)," >&2
    echo "            or set DESTDIR to a staging directory" >&2
    exit 1
fi

say() { echo "install.sh: $*"; }

# --- the program ---------------------------------------------------------------------
if [ "$venv" = yes ]; then
    if [ -n "$DESTDIR" ]; then
        say "note: a venv is not relocatable; its scripts name $DESTDIR$PREFIX, so copy"
        say "      the staged tree to / only through a root that has it at $PREFIX"
    fi
    say "venv $DESTDIR$PREFIX/venv"
    "$PYTHON" -m venv "$DESTDIR$PREFIX/venv"
    "$DESTDIR$PREFIX/venv/bin/python" -m pip install --quiet --disable-pip-version-check "$src"
fi

# --- configuration: never overwrite --------------------------------------------------
install -d -m 0755 "$DESTDIR/etc/robot-app"
if [ -e "$DESTDIR/etc/robot-app/robot.toml" ]; then
    say "keeping $DESTDIR/etc/robot-app/robot.toml (exists)"
else
    install -m 0644 "$src/config/robot.toml" "$DESTDIR/etc/robot-app/robot.toml"
    say "config $DESTDIR/etc/robot-app/robot.toml"
fi

# --- systemd and udev files ----------------------------------------------------------
install -d -m 0755 "$DESTDIR/etc/systemd/system" "$DESTDIR/etc/udev/rules.d" \
    "$DESTDIR/usr/lib/sysusers.d"
# the unit names /opt/robot-app; point it at PREFIX
tmp_unit="$DESTDIR/etc/systemd/system/.robot-app.service.$$"
sed "s|/opt/robot-app/|$PREFIX/|g" "$src/systemd/robot-app.service" > "$tmp_unit"
chmod 0644 "$tmp_unit"
mv -f "$tmp_unit" "$DESTDIR/etc/systemd/system/robot-app.service"
say "unit $DESTDIR/etc/systemd/system/robot-app.service"
install -m 0644 "$src/systemd/99-robot-app.rules" "$DESTDIR/etc/udev/rules.d/99-robot-app.rules"
say "udev rules $DESTDIR/etc/udev/rules.d/99-robot-app.rules"
install -m 0644 "$src/systemd/robot-app.sysusers" "$DESTDIR/usr/lib/sysusers.d/robot-app.conf"
say "sysusers $DESTDIR/usr/lib/sysusers.d/robot-app.conf"

# --- activate (only on this system, only under a running systemd) ------------------
if [ -n "$DESTDIR" ]; then
    say "staged under $DESTDIR; nothing activated"
    exit 0
fi
if [ ! -d /run/systemd/system ]; then
    say "systemd is not running: the user is created at next boot (systemd-sysusers),"
    say "then: systemctl enable --now robot-app"
    exit 0
fi
systemd-sysusers /usr/lib/sysusers.d/robot-app.conf
if command -v udevadm >/dev/null 2>&1; then
    udevadm control --reload && udevadm trigger --subsystem-match=tty --subsystem-match=video4linux
fi
systemctl daemon-reload
say "installed. Start now and at every boot:  systemctl enable --now robot-app"
say "logs: journalctl -u robot-app -f     state: systemctl status robot-app"
