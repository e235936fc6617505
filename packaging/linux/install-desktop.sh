#!/usr/bin/env bash
# Register apdesk with the Linux desktop for this user: menu entry, icon, and the
# application/x-apdesk-project MIME type for *.apdesk.json (opened with apdesk).
#
#   packaging/linux/install-desktop.sh [--exec PATH] [--uninstall]
#
#   --exec PATH   the apdesk executable the menu entry runs (default: 'apdesk' on PATH, as
#                 from pip; give dist/apdesk/apdesk for the frozen bundle)
#   --uninstall   remove what a previous run installed
#
# Installs under ${XDG_DATA_HOME:-~/.local/share}; nothing needs root.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
data="${XDG_DATA_HOME:-$HOME/.local/share}"
exe=apdesk
uninstall=0
while [ $# -gt 0 ]; do
    case "$1" in
        --exec)
            [ -f "$2" ] && [ -x "$2" ] || { echo "install-desktop.sh: '$2' is not an executable file" >&2; exit 2; }
            exe="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"; shift 2 ;;
        --uninstall) uninstall=1; shift ;;
        -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
        *) echo "install-desktop.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

apps="$data/applications"
mime="$data/mime"
icon="$data/icons/hicolor/scalable/apps/apdesk.svg"

refresh() {
    command -v update-mime-database >/dev/null && update-mime-database "$mime" || true
    command -v update-desktop-database >/dev/null && update-desktop-database "$apps" || true
    command -v gtk-update-icon-cache >/dev/null && gtk-update-icon-cache -q -t "$data/icons/hicolor" || true
}

if [ "$uninstall" = 1 ]; then
    rm -f "$apps/apdesk.desktop" "$mime/packages/apdesk-mime.xml" "$icon"
    refresh
    echo "apdesk desktop integration removed from $data"
    exit 0
fi

mkdir -p "$apps" "$mime/packages" "$(dirname "$icon")"
cp "$here/../../apdesk/qt/icons/apdesk.svg" "$icon"
cp "$here/apdesk-mime.xml" "$mime/packages/apdesk-mime.xml"
# a path with spaces must be quoted in Exec (Desktop Entry spec, "The Exec key")
quoted="$exe"
case "$exe" in *" "*) quoted="\"$exe\"" ;; esac
sed -e "s|^Exec=apdesk |Exec=$quoted |" -e "s|^TryExec=apdesk$|TryExec=$exe|" \
    "$here/apdesk.desktop" > "$apps/apdesk.desktop.tmp"
mv "$apps/apdesk.desktop.tmp" "$apps/apdesk.desktop"
refresh
echo "apdesk desktop integration installed in $data (runs: $exe)"
