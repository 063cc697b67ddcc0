#!/usr/bin/env bash
# All tests: the lean build's `cargo test`, then the viewer's render test (feature `render`)
# under Xvfb with Mesa's software Vulkan. Installs what the tests need when it can (root on
# Debian): xvfb and mesa-vulkan-drivers from Debian, the ROBOTIS DynamixelSDK from PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v xvfb-run >/dev/null 2>&1 || need_apt+=(xvfb xauth)
[ -e /usr/share/vulkan/icd.d/lvp_icd.x86_64.json ] || [ -e /usr/share/vulkan/icd.d/lvp_icd.aarch64.json ] || need_apt+=(mesa-vulkan-drivers)
ldconfig -p 2>/dev/null | grep -q libvulkan.so.1 || need_apt+=(libvulkan1)
if [ ${#need_apt[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "installing ${need_apt[*]} (and the X libraries winit loads)"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
            "${need_apt[@]}" libx11-6 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0 >/dev/null
    else
        echo "note: the render test needs: ${need_apt[*]} (not root: not installing)"
    fi
fi
if ! python3 -c "import dynamixel_sdk" >/dev/null 2>&1; then
    python3 -m pip install --quiet --disable-pip-version-check dynamixel-sdk==4.1.0 \
        || echo "note: could not install dynamixel-sdk; its test will say it skipped"
fi

cargo test --locked
cargo test --locked --features render --test render
