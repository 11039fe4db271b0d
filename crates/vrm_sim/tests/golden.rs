//! Golden hashes of every builtin scenario that existed before the `[look]` section:
//! their images, masks and tracked points must stay byte-identical. The hashes were
//! computed with the renderer as it was before looks were added.

use vrm_sim::{RenderedView, Scenario, Scene, Simulator};

/// FNV-1a, 64 bits: small, dependency free and stable across platforms.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
}

fn hash_view(h: &mut Fnv, v: &RenderedView) {
    h.bytes(v.camera.as_bytes());
    h.u64(u64::from(v.image.width()));
    h.u64(u64::from(v.image.height()));
    h.bytes(v.image.as_raw());
    for m in [&v.robot_mask, &v.obstacle_mask] {
        for y in 0..m.height() {
            for x in 0..m.width() {
                h.bytes(&[u8::from(m.get(x, y))]);
            }
        }
    }
    h.u64(v.tracked_points.len() as u64);
    for p in &v.tracked_points {
        h.bytes(format!("{p:?}").as_bytes());
    }
}

/// Hash of a scenario's rendering: three frames of the robot alone (with noise when the
/// scenario has it), the background, the obstacles, and two poses with the obstacles.
fn sim_hash(sim: &Simulator) -> u64 {
    let mut h = Fnv::new();
    for f in sim.frames(3, 7) {
        for v in &f.views {
            hash_view(&mut h, v);
        }
    }
    for v in sim.render_background().iter().chain(&sim.render_obstacles()) {
        hash_view(&mut h, v);
    }
    for (i, q) in sim.sample_configurations(2, 99).iter().enumerate() {
        for v in &sim.render(q, Scene::RobotAndObstacles, i as u64) {
            hash_view(&mut h, v);
        }
    }
    h.0
}

const GOLDEN: &[(&str, u64)] = &[
    ("planar2", 0x6ff628a67bf9fa36),
    ("planar3", 0xdd5916c4478be800),
    ("scara", 0x7c943523abc4d770),
    ("mobile", 0x41f5622796a19e18),
    ("crs_a465", 0x573425c92e521c1f),
    ("elbow_3cam", 0x86667ee476302312),
];

#[test]
fn builtins_without_a_look_render_byte_identically() {
    let mut got = Vec::new();
    for (name, _) in GOLDEN {
        got.push((*name, sim_hash(&Simulator::builtin(name).unwrap())));
    }
    let report: Vec<String> = got.iter().map(|(n, h)| format!("(\"{n}\", 0x{h:016x}),")).collect();
    for ((name, want), (_, h)) in GOLDEN.iter().zip(&got) {
        assert_eq!(*h, *want, "{name} renders differently; hashes now:\n{}", report.join("\n"));
    }
}

/// The noise path: two builtins with pixel noise switched on.
#[test]
fn noisy_builtins_render_byte_identically() {
    for (name, sigma, want) in [("planar2", "3.0", 0x54f7_75c4_3d04_268f), ("crs_a465", "2.0", 0xb558_56c2_99de_f606)] {
        let text = Scenario::builtin(name).unwrap().toml_text().replacen(
            "noise_sigma = 0.0",
            &format!("noise_sigma = {sigma}"),
            1,
        );
        let sim = Simulator::new(Scenario::from_toml_str(&text, "noisy").unwrap()).unwrap();
        assert_eq!(sim_hash(&sim), want, "{name} with noise: 0x{:016x}", sim_hash(&sim));
    }
}
#[test]
fn golden_list_covers_every_builtin_without_a_look() {
    for name in Scenario::builtin_names() {
        let s = Scenario::builtin(name).unwrap();
        if s.look.is_none() {
            assert!(GOLDEN.iter().any(|(n, _)| n == name), "{name} has no golden hash");
        }
    }
}
