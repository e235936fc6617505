#!/usr/bin/env bash
# Register apdesk with the Linux desktop for this user: menu entry, icon (SVG and the PNG sizes),
# AppStream metadata, and the application/x-apdesk-project MIME type for *.apdesk.json (opened with apdesk).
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
icons_src="$here/../../apdesk/qt/icons"
metainfo="$data/metainfo/io.github.apdesk.apdesk.metainfo.xml"
png_icons() {  # the installed PNG path of each rendered size
    local png size
    for png in "$icons_src"/apdesk-*.png; do
        size="${png##*/apdesk-}"; size="${size%.png}"
        echo "$png $data/icons/hicolor/${size}x${size}/apps/apdesk.png"
    done
}

refresh() {
    command -v update-mime-database >/dev/null && update-mime-database "$mime" || true
    command -v update-desktop-database >/dev/null && update-desktop-database "$apps" || true
    command -v gtk-update-icon-cache >/dev/null && gtk-update-icon-cache -q -t "$data/icons/hicolor" || true
}

if [ "$uninstall" = 1 ]; then
    rm -f "$apps/apdesk.desktop" "$mime/packages/apdesk-mime.xml" "$icon" "$metainfo"
    png_icons | while read -r _ dest; do rm -f "$dest"; done
    refresh
    echo "apdesk desktop integration removed from $data"
    exit 0
fi

mkdir -p "$apps" "$mime/packages" "$(dirname "$icon")" "$(dirname "$metainfo")"
cp "$icons_src/apdesk.svg" "$icon"
png_icons | while read -r src dest; do mkdir -p "$(dirname "$dest")"; cp "$src" "$dest"; done
cp "$here/apdesk.metainfo.xml" "$metainfo"
cp "$here/apdesk-mime.xml" "$mime/packages/apdesk-mime.xml"
# a path with spaces must be quoted in Exec (Desktop Entry spec, "The Exec key")
quoted="$exe"
case "$exe" in *" "*) quoted="\"$exe\"" ;; esac
sed -e "s|^Exec=apdesk |Exec=$quoted |" -e "s|^TryExec=apdesk$|TryExec=$exe|" \
    "$here/apdesk.desktop" > "$apps/apdesk.desktop.tmp"
mv "$apps/apdesk.desktop.tmp" "$apps/apdesk.desktop"
refresh
echo "apdesk desktop integration installed in $data (runs: $exe)"
