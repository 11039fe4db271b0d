#!/usr/bin/env bash
# The full chain with real ROS 2 nodes on DDS:
#
#   rclpy node (rmw_fastrtps_cpp) --DDS--> zenoh-plugin-ros2dds 1.10.2 --zenoh--> vrm serve
#   rclpy subscriber <--DDS-- JointTrajectory <--zenoh-- the plan a zenoh controller asked for
#
# A recording is simulated (ROS 2 sensor_msgs/msg/Image and JointState); an rclpy node
# publishes its messages; `vrm serve` (bridge mode, learning with no roadmap yet) builds
# its roadmap from them; a controller plans from the first frame set's node to the last's;
# an rclpy subscriber on /vrm/<robot>/path/joint_trajectory checks the trajectory against
# the recorded joint states (crates/vrm_zenoh/tests/python/ros2_e2e.py).
#
# usage: scripts/ros2-e2e.sh [--check]
#   --check   install nothing: exit 77 naming the missing prerequisite (what the test does)
# env:    VRM_BIN (default: target/release/vrm, built if missing), ROS_DOMAIN_ID (default: 20-99
#         from the PID),
#         VRM_E2E_FRAMES (default 150)
# Prerequisites it installs: cmake and libclang-dev (apt-get; the plugin builds CycloneDDS
# and its bindings), the bridge
# (tools/ros2dds-bridge: zenoh 1.10.2 with the plugin linked in, into .tools/), the Python
# environment of scripts/python-env.sh (rclpy and the ROS 2 message packages).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
check_only=0
[ "${1:-}" = "--check" ] && check_only=1
skip() { echo "ros2-e2e: SKIPPED: $*" >&2; exit 77; }
say() { echo "ros2-e2e: $*" >&2; }
t0=$(date +%s)

bridge_dir="$root/.tools/ros2dds-bridge"
bridge="$bridge_dir/bin/vrm-ros2dds-bridge"
if ! [ -x "$bridge" ]; then
    [ "$check_only" = 1 ] && skip "no $bridge (scripts/ros2-e2e.sh without --check builds it: cmake, libclang and about 8 minutes)"
    # CycloneDDS is built with cmake; its Rust bindings are generated with libclang.
    if ! command -v cmake >/dev/null || ! ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1; then
        say "installing cmake and libclang-dev"
        apt-get install -y cmake libclang-dev >&2 || { apt-get update >&2 && apt-get install -y cmake libclang-dev >&2; }
    fi
    say "building the zenoh-plugin-ros2dds bridge into $bridge_dir"
    # In a temporary target directory, which cargo removes afterwards (1.1 GB).
    cargo install --locked --path tools/ros2dds-bridge --root "$bridge_dir" >&2
fi
t_bridge=$(date +%s)

if [ -n "${VRM_PYTHON:-}" ] && [ -x "$VRM_PYTHON" ]; then
    python="$VRM_PYTHON"
elif [ "$check_only" = 1 ] && ! [ -x "$root/.venv/bin/python" ]; then
    skip "no Python environment (scripts/python-env.sh makes it)"
else
    python="$("$root/scripts/python-env.sh")"
fi
"$python" -c "import rclpy, zenoh, mcap" 2>/dev/null || skip "$python lacks rclpy, zenoh or mcap"

vrm="${VRM_BIN:-$root/target/release/vrm}"
if ! [ -x "$vrm" ]; then
    [ "$check_only" = 1 ] && skip "no vrm binary at $vrm (set VRM_BIN)"
    cargo build --release --locked -p vrm_cli >&2
fi
t_prereq=$(date +%s)

work="$(mktemp -d)"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

frames="${VRM_E2E_FRAMES:-150}"
# A domain of its own (0-101 are safe on Linux), so that other ROS 2 graphs on the subnet
# stay out of the run.
domain="${ROS_DOMAIN_ID:-$((20 + $$ % 80))}"
# Two free loopback ports: the bridge's listener and the service's.
read -r port_bridge port_service < <("$python" - <<'EOF'
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])
EOF
)

say "simulating $frames frame sets of crs_a465 (two cameras, ROS 2 Image and JointState)"
"$vrm" simulate crs_a465 --samples "$frames" --seed 7 --image-format ros2 \
    --out "$work/rec.mcap" --background "$work/bg.mcap" -q >&2

# DDS discovery at ROS 2's default range (the subnet, multicast): FastDDS (rclpy) and
# CycloneDDS (the bridge) did not find each other with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
# ROS_DISTRO tells the bridge which ros_discovery_info type the nodes publish (Kilted's wheels).
export ROS_DOMAIN_ID="$domain" RMW_IMPLEMENTATION=rmw_fastrtps_cpp ROS_DISTRO=kilted
cat > "$work/bridge.json5" <<EOF
{
  mode: "peer",
  listen: { endpoints: ["tcp/127.0.0.1:$port_bridge"] },
  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },
  plugins: { ros2dds: { domain: $domain } },
}
EOF
"$bridge" "$work/bridge.json5" > "$work/bridge.log" 2>&1 &
pids+=($!)

cat > "$work/zenoh.json5" <<EOF
{
  mode: "peer",
  connect: { endpoints: ["tcp/127.0.0.1:$port_bridge"] },
  listen: { endpoints: ["tcp/127.0.0.1:$port_service"] },
  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },
}
EOF
# The recording's camera topics, as the bridge forwards them (topic /a/b on key a/b).
cameras="$("$python" - "$work/rec.mcap" <<'EOF'
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    summary = make_reader(f).get_summary()
for ch in summary.channels.values():
    if summary.schemas[ch.schema_id].name == "sensor_msgs/msg/Image":
        name = ch.topic.strip("/").split("/")[0]
        print(f'[[cameras]]\nname = "{name}"\ntopic = "{ch.topic}"\nformat = "ros2_image"\n')
EOF
)"
cat > "$work/vrm.toml" <<EOF
robot = "arm1"
zenoh_config = "$work/zenoh.json5"

[roadmap]
file = "$work/arm1.vrm"
learn = true
initial_frame_sets = $((frames / 2))
background = "$work/bg.mcap"

$cameras
[joints]
topic = "/joint_states"
EOF
"$vrm" serve --config "$work/vrm.toml" > "$work/serve.log" 2>&1 &
pids+=($!)

say "bridge on :$port_bridge, vrm serve on :$port_service, ROS_DOMAIN_ID $domain"
t_run=$(date +%s)
if ! "$python" crates/vrm_zenoh/tests/python/ros2_e2e.py "$work/rec.mcap" "tcp/127.0.0.1:$port_service" arm1 "$frames" \
    > "$work/result.json"; then
    say "failed; the bridge's log:"; tail -20 "$work/bridge.log" >&2
    say "vrm serve's log:"; tail -20 "$work/serve.log" >&2
    cat "$work/result.json" >&2 || true
    exit 1
fi
t_end=$(date +%s)
cat "$work/result.json"
say "passed: prerequisites $((t_prereq - t0)) s (bridge $((t_bridge - t0)) s), chain $((t_end - t_run)) s"
