#!/usr/bin/env bash
# A stand-in for python:3.11-slim, for a Docker engine that cannot pull images (no registry):
# Debian bookworm (Python 3.11) made with debootstrap from the Debian mirror this machine's apt
# already uses, a venv at /usr/local/py first on PATH (so `pip install` behaves as in the
# official image), and this machine's CA bundle (so that pip in a build trusts what this
# machine trusts). Run as root; needs debootstrap and a running Docker engine.
#
#   docker/stand-in-base.sh [TAG]        # default tag: etc-cosim-base:3.11-bookworm
#   docker compose ... build --build-arg PYTHON_IMAGE=TAG   (or ETC_COSIM_PYTHON_IMAGE=TAG)
#
# MIRROR=URL overrides the mirror. An image already tagged TAG is left alone (FORCE=1 rebuilds).
set -euo pipefail

TAG="${1:-etc-cosim-base:3.11-bookworm}"
CA_BUNDLE="${CA_BUNDLE:-/etc/ssl/certs/ca-certificates.crt}"
PY_PATH="/usr/local/py/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"

if [[ "${FORCE:-0}" != 1 ]] && docker image inspect "$TAG" >/dev/null 2>&1; then
    echo "stand-in base image $TAG already present"
    exit 0
fi

mirror() {   # the first Debian archive (not the security one) among apt's sources
    local f
    for f in /etc/apt/sources.list.d/*.sources; do
        [[ -f "$f" ]] || continue
        awk '/^URIs:/ {for (i = 2; i <= NF; i++) print $i}' "$f"
    done
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
        [[ -f "$f" ]] || continue
        awk '$1 == "deb" {for (i = 2; i <= NF; i++) if ($i ~ /^[a-z]+:\/\//) {print $i; break}}' "$f"
    done
}
MIRROR="${MIRROR:-$(mirror | grep -E '/debian/?$' | head -n 1)}"
if [[ -z "$MIRROR" ]]; then
    echo "stand-in-base: no Debian mirror in apt's sources; set MIRROR=URL" >&2
    exit 1
fi
command -v debootstrap >/dev/null || { echo "stand-in-base: debootstrap is missing" >&2; exit 1; }

ROOTFS="$(mktemp -d)"
trap 'rm -rf "$ROOTFS"' EXIT
echo "stand-in base image $TAG: debootstrap bookworm from $MIRROR"
debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates \
    bookworm "$ROOTFS" "$MIRROR" >"$ROOTFS.log" 2>&1 || {
    tail -n 20 "$ROOTFS.log" >&2; rm -f "$ROOTFS.log"; exit 1; }
rm -f "$ROOTFS.log"
chroot "$ROOTFS" python3 -m venv /usr/local/py
cp "$CA_BUNDLE" "$ROOTFS/etc/ssl/certs/ca-certificates.crt"
rm -rf "$ROOTFS"/var/cache/apt/archives/*.deb "$ROOTFS"/var/lib/apt/lists/*
tar -C "$ROOTFS" -c . | docker import --change "ENV PATH=$PY_PATH" \
    --change 'CMD ["python3"]' - "$TAG" >/dev/null
echo "stand-in base image $TAG: $(docker run --rm "$TAG" python --version)"
