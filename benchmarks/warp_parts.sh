#!/usr/bin/env bash
# warp-lang for an offline GPU host that takes at most 64 MiB per transfer (docs/PERFORMANCE.md, "MuJoCo Warp").
#   bash benchmarks/warp_parts.sh pack [VERSION]   # here: .wx/a (part00) and .wx/b (part01, part02), git-ignored
#   bash benchmarks/warp_parts.sh stash            # there, once per transfer: copy the parts carried now to /tmp/wx
#   bash benchmarks/warp_parts.sh unpack           # there, once all parts are in /tmp/wx: warp into /tmp/site
# The CPU compiler (warp-clang.so) is left out, warp.so is xz-compressed: 150 MB of wheel become 83 MB of parts.
set -euo pipefail
case "${1:-}" in
  pack)
    root=$(git rev-parse --show-toplevel); cd "$root"
    grep -qx '/.wx/' .git/info/exclude 2>/dev/null || echo '/.wx/' >> .git/info/exclude
    work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
      --platform manylinux_2_28_x86_64 -d "$work" "warp-lang==${2:-1.20.1}"
    (cd "$work" && unzip -q warp_lang-*.whl 'warp/*' -x 'warp/examples/*' 'warp/tests/*' 'warp/bin/warp-clang.so')
    xz -T0 -6 "$work/warp/bin/warp.so"
    tar -czf "$work/warp.tgz" -C "$work" warp
    rm -rf .wx && mkdir -p .wx/a .wx/b
    split -b 29000000 -d "$work/warp.tgz" "$work/part"
    mv "$work/part00" .wx/a/ && mv "$work"/part0[1-9] .wx/b/
    du -sh .wx/a .wx/b ;;
  stash)
    mkdir -p /tmp/wx && cp .wx/*/part* /tmp/wx/ && ls /tmp/wx ;;
  unpack)
    mkdir -p /tmp/site && cat /tmp/wx/part* | tar -xzf - -C /tmp/site && xz -d -f -T0 /tmp/site/warp/bin/warp.so.xz
    python3 -c "import warp; print('warp', warp.__version__)" ;;
  *) echo "usage: $0 pack [VERSION] | stash | unpack" >&2; exit 2 ;;
esac
