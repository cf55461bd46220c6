#!/usr/bin/env bash
# A real Blender binary for the tests: Debian 13 (trixie) in a chroot with Debian's blender
# (4.3.x on Debian's Python 3.13 and numpy 2.x), Xvfb and the tools to grab the X screen.
#
#   tools/debian_blender.sh build          make the chroot once (cached; ~3-5 min, ~1.6 GB)
#   tools/debian_blender.sh run CMD...     run CMD inside it (HOME=/root), /proc and /dev
#                                          mounted only while it runs, always unmounted
#   tools/debian_blender.sh path           print the chroot folder
#
# The folder is $MOCAP_CLEAN_DEBIAN_ROOT, by default /var/cache/mocap_clean/debian13: outside
# the work tree, so a fresh clone on the same machine reuses it. Needs root (CI and the
# development machines run as root) and Debian's package mirror.
set -euo pipefail

ROOT="${MOCAP_CLEAN_DEBIAN_ROOT:-/var/cache/mocap_clean/debian13}"
STAMP="$ROOT/.mocap_clean_ready"
PACKAGES="blender python3-numpy xvfb xauth libgl1-mesa-dri x11-apps imagemagick"
MIRROR="${MOCAP_CLEAN_DEBIAN_MIRROR:-http://deb.debian.org/debian}"

mounted=()
cleanup() {
    local m
    for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do
        m="${mounted[$i]}"
        umount "$m" 2>/dev/null || umount -l "$m" 2>/dev/null || true
    done
    mounted=()
}
trap cleanup EXIT INT TERM

mount_pseudo() {
    if ! mountpoint -q "$ROOT/proc"; then
        mount -t proc proc "$ROOT/proc"
        mounted+=("$ROOT/proc")
    fi
    if ! mountpoint -q "$ROOT/dev"; then
        mount --bind /dev "$ROOT/dev"
        mounted+=("$ROOT/dev")
    fi
}

build() {
    if [[ -f "$STAMP" ]]; then
        return 0
    fi
    if [[ $(id -u) -ne 0 ]]; then
        echo "debian_blender.sh: building the chroot needs root" >&2
        exit 77
    fi
    if ! command -v debootstrap >/dev/null; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
    fi
    # A half-made folder from an interrupted build is started again from nothing.
    rm -rf "$ROOT"
    mkdir -p "$(dirname "$ROOT")"
    local tmp="$ROOT.partial"
    rm -rf "$tmp"
    debootstrap --variant=minbase trixie "$tmp" "$MIRROR" >"$(dirname "$ROOT")/debootstrap.log" 2>&1 \
        || { tail -20 "$(dirname "$ROOT")/debootstrap.log" >&2; exit 1; }
    mv "$tmp" "$ROOT"
    cp /etc/resolv.conf "$ROOT/etc/resolv.conf"
    mount_pseudo
    chroot "$ROOT" bash -c "export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && \
        apt-get install -y -qq --no-install-recommends $PACKAGES >/dev/null && apt-get clean"
    # No splash screen in the UI runs: it covers the middle of the window.
    chroot "$ROOT" bash -c "HOME=/root blender -b --factory-startup --python-expr \
        'import bpy; bpy.context.preferences.view.show_splash = False; bpy.ops.wm.save_userpref()'" \
        >/dev/null 2>&1
    chroot "$ROOT" blender --version | head -1 >"$STAMP"
    cleanup
}

case "${1:-}" in
    build)
        build
        cat "$STAMP"
        ;;
    run)
        shift
        [[ -f "$STAMP" ]] || { echo "debian_blender.sh: no chroot; run '$0 build'" >&2; exit 77; }
        mount_pseudo
        rc=0
        chroot "$ROOT" env -i HOME=/root PATH=/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 "$@" || rc=$?
        cleanup
        exit "$rc"
        ;;
    path)
        echo "$ROOT"
        ;;
    *)
        echo "usage: $0 build | run CMD... | path" >&2
        exit 2
        ;;
esac
