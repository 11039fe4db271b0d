//! zenoh with the `ros2dds` plugin linked in statically: a router-less peer that bridges
//! the ROS 2 DDS graph on this host to zenoh, as `zenoh-bridge-ros2dds` does.
//!
//! `vrm-ros2dds-bridge CONFIG.json5`: the zenoh configuration, whose `plugins.ros2dds`
//! section configures the bridge (domain, namespace, allow lists); see
//! `scripts/ros2-e2e.sh`.

use zenoh::config::Config;
use zenoh::internal::plugins::PluginsManager;
use zenoh::internal::runtime::RuntimeBuilder;

#[tokio::main]
async fn main() {
    zenoh::init_log_from_env_or("warn");
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: vrm-ros2dds-bridge CONFIG.json5");
        std::process::exit(2);
    };
    let mut config = match Config::from_file(&path) {
        Ok(config) => config,
        Err(e) => {
            eprintln!("vrm-ros2dds-bridge: {path}: {e}");
            std::process::exit(2);
        }
    };
    // The plugin's publication caches need timestamps; loading declares the static plugin.
    for (key, value) in [("timestamping/enabled", "true"), ("plugins_loading/enabled", "true")] {
        if let Err(e) = config.insert_json5(key, value) {
            eprintln!("vrm-ros2dds-bridge: {key}: {e}");
            std::process::exit(2);
        }
    }
    let mut plugins = PluginsManager::static_plugins_only();
    plugins.declare_static_plugin::<zenoh_plugin_ros2dds::ROS2Plugin, &str>("ros2dds", true);
    let mut runtime = match RuntimeBuilder::new(config).plugins_manager(plugins).build().await {
        Ok(runtime) => runtime,
        Err(e) => {
            eprintln!("vrm-ros2dds-bridge: starting zenoh: {e}");
            std::process::exit(1);
        }
    };
    if let Err(e) = runtime.start().await {
        eprintln!("vrm-ros2dds-bridge: starting the runtime: {e}");
        std::process::exit(1);
    }
    println!("vrm-ros2dds-bridge: running");
    let _ = tokio::signal::ctrl_c().await;
}
