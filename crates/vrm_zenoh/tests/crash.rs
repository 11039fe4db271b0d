//! The learning service killed and restarted recovers every frame set it had journaled,
//! equal by content to what was published: killed with SIGKILL while learning, killed by a
//! fail point in the middle of a journal append, between the checkpoint's two files and
//! during the roadmap's save; restarted on a journal whose tail was torn or damaged; and
//! run on a disk that fills up.
//!
//! The service runs in a child process: this test binary re-run with `VRM_ZENOH_CHILD` set,
//! which makes `child_service` serve until killed. A fail point (`FAILPOINTS`, the `fail`
//! crate) aborts the child at the named place: no destructor runs and nothing is flushed,
//! as with a kill.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Child, Command, Stdio};

use crate::common::*;
use vrm_zenoh::{ServeConfig, Status, VrmService};

const CHILD: &str = "VRM_ZENOH_CHILD";

/// Not a test of its own: the child process's body (returns at once in a normal run).
#[test]
fn child_service() {
    let Ok(config) = std::env::var(CHILD) else { return };
    let config: ServeConfig = serde_json::from_str(&config).unwrap();
    let _failpoints = fail::FailScenario::setup();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let _service = VrmService::start(config).await.unwrap();
        std::future::pending::<()>().await;
    });
}

fn spawn_child(config: &ServeConfig) -> Child {
    spawn_child_failing(config, "")
}

/// The child, with the `fail` crate's `FAILPOINTS` set to `failpoints`.
fn spawn_child_failing(config: &ServeConfig, failpoints: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "crash::child_service", "--nocapture", "--test-threads", "1"])
        .env(CHILD, serde_json::to_string(config).unwrap())
        .env("FAILPOINTS", failpoints)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// The child's status, by querying `vrm/<robot>/status` (None until it answers).
async fn status(session: &zenoh::Session) -> Option<Status> {
    let replies = session.get(format!("vrm/{ROBOT}/status")).await.unwrap();
    let reply = replies.recv_async().await.ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

async fn wait_status(session: &zenoh::Session, what: &str, cond: impl Fn(&Status) -> bool) -> Status {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = status(session).await {
            if cond(&s) {
                return s;
            }
        }
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sigkill_while_learning_then_restart_recovers_every_frame_set() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    let port = port();
    // Learning from nothing: the first build (and its checkpoint) after at least 30 frame
    // sets (taken 10 at a time, so at most 39), no other checkpoint: the rest is only in
    // the journal when the process is killed.
    let mut config = serve_config(port, &file, true);
    config.roadmap.initial_frame_sets = 30;
    config.roadmap.insert_batch = 10;
    config.roadmap.checkpoint_every_sets = 1000;
    let sets = frame_sets(&sim, 70, 6, 1_000_000_000_000);

    let mut child = spawn_child(&config);
    let robot = client_retrying(port).await;
    publish_sets(&robot, &sets).await;
    // Killed once every frame set is journaled and the first build is checkpointed: the
    // frame sets after it are in the journal only.
    let before = wait_status(&robot, "70 journaled frame sets and the first checkpoint", |s| {
        s.count("frame_sets_journaled") == 70 && s.count("checkpoints") == 1
    })
    .await;
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    robot.close().await.unwrap();
    assert_eq!(before.count("checkpoints"), 1, "{before:?}");

    let mut child = spawn_child(&config);
    let watcher = client_retrying(port).await;
    let after = wait_status(&watcher, "the roadmap holding all 70", |s| s.nodes == 70).await;
    child.kill().unwrap();
    child.wait().unwrap();
    watcher.close().await.unwrap();

    // Replayed exactly the frame sets past the last checkpoint, none twice.
    let replayed = after.count("frame_sets_replayed");
    assert!((31..=40).contains(&replayed), "replayed {replayed}: {after:?}");
    assert_eq!(after.count("frame_sets_inserted"), replayed);
    // The journal held them byte for byte: the roadmap's nodes are the published frame sets.
    let rm = vrm_core::roadmap::Roadmap::load(&file).unwrap();
    let checkpointed = rm.len();
    assert_eq!(checkpointed as u64 + replayed, 70, "checkpoint {checkpointed} + replayed {replayed}");
    for (node, fs) in rm.nodes().iter().zip(&sets) {
        assert_eq!(node.time_ns, fs.time_ns);
        assert_eq!(node.joints.as_ref(), Some(&fs.joints.as_ref().unwrap().positions));
    }
}

/// A client of the child service: `zenoh::open` in client mode fails until the child listens.
async fn client_retrying(port: u16) -> zenoh::Session {
    let start = std::time::Instant::now();
    loop {
        match client(port, &[]).await {
            Ok(s) => return s,
            Err(e) => assert!(start.elapsed() < TIMEOUT, "the child never listened: {e}"),
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
}

/// The learning configuration of the matrix: the first build after 30 frame sets (taken 10
/// at a time), a checkpoint every 20 frame sets after it.
fn matrix_config(port: u16, file: &std::path::Path) -> ServeConfig {
    let mut config = serve_config(port, file, true);
    config.roadmap.initial_frame_sets = 30;
    config.roadmap.insert_batch = 10;
    config.roadmap.checkpoint_every_sets = 20;
    config
}

/// Polls the child's status until it exits (a fail point aborted it); the last status seen
/// and how it ended.
async fn watch_until_exit(child: &mut Child, session: &zenoh::Session) -> (Option<Status>, std::process::ExitStatus) {
    let start = std::time::Instant::now();
    let mut last = None;
    loop {
        if let Some(exit) = child.try_wait().unwrap() {
            return (last, exit);
        }
        if let Some(s) = status(session).await {
            last = Some(s);
        }
        assert!(start.elapsed() < TIMEOUT, "the child was not killed by its fail point: {last:?}");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
}

/// Restarts the service in this process on the same files, waits until every replayed frame
/// set is inserted, closes it (its final checkpoint saves the roadmap) and returns its status
/// and the roadmap file.
async fn restart_and_close(config: &ServeConfig) -> (Status, vrm_core::roadmap::Roadmap) {
    let service = VrmService::start(config.clone()).await.unwrap();
    let start = std::time::Instant::now();
    let status = loop {
        let s = service.status();
        if s.nodes > 0 && s.count("frame_sets_inserted") == s.count("frame_sets_replayed") {
            break s;
        }
        assert!(start.elapsed() < TIMEOUT, "the restarted service never inserted its replay: {s:?}");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    };
    service.close().await.unwrap();
    (status, vrm_core::roadmap::Roadmap::load(&config.roadmap.file).unwrap())
}

/// The roadmap's nodes are the first `rm.len()` published frame sets, in order, equal by
/// content (see [`assert_nodes_are`]).
fn assert_nodes_are_the_published(rm: &vrm_core::roadmap::Roadmap, sets: &[vrm_core::FrameSet]) {
    assert!(rm.len() <= sets.len(), "{} nodes, {} published", rm.len(), sets.len());
    assert_nodes_are(rm, &sets[..rm.len()]);
}

/// The roadmap's nodes are `sets`, in order, equal by content: stamps, joint positions, and
/// every foreground pixel's colour equal to the published image's.
fn assert_nodes_are(rm: &vrm_core::roadmap::Roadmap, sets: &[vrm_core::FrameSet]) {
    assert_eq!(rm.len(), sets.len(), "nodes");
    assert_eq!(rm.views().len(), 1);
    let store = &rm.views()[0];
    for (i, (node, fs)) in rm.nodes().iter().zip(sets).enumerate() {
        assert_eq!(node.time_ns, fs.time_ns, "node {i}");
        assert_eq!(node.joints.as_ref(), Some(&fs.joints.as_ref().unwrap().positions), "node {i}");
        let image = &fs.views[0].image;
        assert_eq!((store.width(), store.height()), (image.width(), image.height()), "the working resolution");
        let mask = store.mask(i).unwrap();
        let fg = store.try_foreground(i).unwrap();
        let mut pixels = 0;
        for y in 0..image.height() {
            for x in 0..image.width() {
                if mask.get(x, y) {
                    pixels += 1;
                    assert_eq!(fg.get(x, y), image.get(x, y), "node {i}, pixel ({x}, {y})");
                }
            }
        }
        assert!(pixels > 0, "node {i} has an empty mask");
    }
}

fn exited_by_abort(exit: std::process::ExitStatus) -> bool {
    use std::os::unix::process::ExitStatusExt as _;
    exit.signal() == Some(6)
}

/// One row of the matrix: the child runs with `failpoints` until it aborts, then the service
/// restarts on its files. Returns the last status seen before the kill, the restarted
/// service's status and its roadmap.
async fn crash_case(
    failpoints: &str,
    sets: &[vrm_core::FrameSet],
    dir: &std::path::Path,
    before_restart: impl FnOnce(&ServeConfig),
) -> (Status, Status, vrm_core::roadmap::Roadmap) {
    let port = port();
    let config = matrix_config(port, &dir.join("arm1.vrm"));
    let mut child = spawn_child_failing(&config, failpoints);
    let robot = client_retrying(port).await;
    let publisher = {
        let robot = robot.clone();
        let sets = sets.to_vec();
        tokio::spawn(async move { publish_sets(&robot, &sets).await })
    };
    let (last, exit) = watch_until_exit(&mut child, &robot).await;
    assert!(exited_by_abort(exit), "{failpoints}: the child ended with {exit:?}, not its fail point's abort");
    publisher.abort();
    let _ = publisher.await;
    robot.close().await.unwrap();
    let last = last.expect("no status before the kill");
    before_restart(&config);
    let (after, rm) = restart_and_close(&config).await;
    assert_nodes_are_the_published(&rm, sets);
    // Nothing journaled is lost: the last status seen before the kill counted no more.
    assert!(
        rm.len() as u64 >= last.count("frame_sets_journaled"),
        "{failpoints}: {} nodes after the restart, {} journaled before the kill",
        rm.len(),
        last.count("frame_sets_journaled")
    );
    // The row of the crash matrix (docs/results.md); in flight: images received and not
    // journaled at the last status before the kill (one camera: one image a frame set).
    eprintln!(
        "crash matrix | {failpoints} | journaled before {} | back after {} | in flight {}",
        last.count("frame_sets_journaled"),
        rm.len(),
        last.count("images_received").saturating_sub(last.count("frame_sets_journaled"))
    );
    (last, after, rm)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_kill_in_the_middle_of_a_journal_append_loses_only_that_frame_set() {
    let sets = frame_sets(&sim(), 70, 11, 1_000_000_000_000);
    let dir = tempfile::tempdir().unwrap();
    // Aborted while appending the 46th frame set, its bytes half on disk.
    let (last, after, rm) = crash_case("journal-append-torn=45*off->return", &sets, dir.path(), |_| {}).await;
    assert_eq!(rm.len(), 45, "last status before the kill: {last:?}");
    assert_eq!(after.count("journal_files_damaged"), 1, "{after:?}");
    assert!(after.last_errors.iter().any(|e| e.contains("torn tail")), "{:?}", after.last_errors);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_kill_between_the_checkpoints_two_files_replays_from_the_previous_state() {
    let sets = frame_sets(&sim(), 70, 12, 1_000_000_000_000);
    let dir = tempfile::tempdir().unwrap();
    // The first checkpoint is the first build's; the kill comes at the second, after
    // checkpoint.json names the new state and before the roadmap file has it.
    let mut at_kill = None;
    let (last, after, rm) = crash_case("checkpoint-between-files=1*off->return", &sets, dir.path(), |config| {
        let journal = vrm_zenoh::journal::Journal::open(&config.journal_dir()).unwrap();
        let c = journal.checkpoint().unwrap().unwrap();
        let nodes = vrm_core::roadmap::Roadmap::load(&config.roadmap.file).unwrap().len();
        at_kill = Some((c, nodes));
    })
    .await;
    let (c, nodes) = at_kill.unwrap();
    assert_ne!(c.current.nodes, nodes, "checkpoint.json names the state the save never wrote: {c:?}");
    assert_eq!(c.previous.nodes, nodes, "{c:?}");
    assert_eq!(after.count("frame_sets_replayed") as usize + nodes, rm.len(), "{after:?}");
    assert!(rm.len() >= c.current.covered as usize, "{} nodes, {c:?}; before the kill {last:?}", rm.len());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_kill_during_the_roadmap_save_keeps_the_previous_file_and_clears_the_partial_one() {
    let sets = frame_sets(&sim(), 70, 13, 1_000_000_000_000);
    let dir = tempfile::tempdir().unwrap();
    let mut at_kill = None;
    let (_, after, rm) = crash_case("roadmap-save-torn=1*off->return", &sets, dir.path(), |config| {
        let partials: Vec<_> = std::fs::read_dir(config.roadmap.file.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".arm1.vrm.partial-"))
            .collect();
        // The previous save's file is whole and loads.
        let nodes = vrm_core::roadmap::Roadmap::load(&config.roadmap.file).unwrap().len();
        at_kill = Some((partials, nodes));
    })
    .await;
    let (partials, nodes) = at_kill.unwrap();
    assert_eq!(partials.len(), 1, "the killed save's temporary file: {partials:?}");
    assert_eq!(after.count("frame_sets_replayed") as usize + nodes, rm.len(), "{after:?}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-"))
        .collect();
    assert!(left.is_empty(), "the restart removes the unfinished save: {left:?}");
}

/// Runs the child until all `sets` are journaled and the first build is checkpointed, then
/// SIGKILLs it; returns the configuration.
async fn learn_then_sigkill(dir: &std::path::Path, sets: &[vrm_core::FrameSet]) -> ServeConfig {
    let port = port();
    let mut config = matrix_config(port, &dir.join("arm1.vrm"));
    config.roadmap.checkpoint_every_sets = 1000;
    let mut child = spawn_child(&config);
    let robot = client_retrying(port).await;
    publish_sets(&robot, sets).await;
    let n = sets.len() as u64;
    wait_status(&robot, "every frame set journaled", |s| {
        s.count("frame_sets_journaled") == n && s.count("checkpoints") == 1
    })
    .await;
    child.kill().unwrap();
    child.wait().unwrap();
    robot.close().await.unwrap();
    config
}

fn last_journal_file(config: &ServeConfig) -> std::path::PathBuf {
    let journal = vrm_zenoh::journal::Journal::open(&config.journal_dir()).unwrap();
    journal.files().unwrap().pop().unwrap().path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_torn_journal_tail_loses_only_the_torn_frame_set() {
    let sets = frame_sets(&sim(), 60, 14, 1_000_000_000_000);
    let dir = tempfile::tempdir().unwrap();
    let config = learn_then_sigkill(dir.path(), &sets).await;
    let file = last_journal_file(&config);
    let len = std::fs::metadata(&file).unwrap().len();
    // Cut inside the last frame set's chunk (a planar2 frame set takes a few kB).
    std::fs::OpenOptions::new().write(true).open(&file).unwrap().set_len(len - 200).unwrap();
    let (after, rm) = restart_and_close(&config).await;
    assert_nodes_are_the_published(&rm, &sets);
    assert_eq!(rm.len(), 59, "{after:?}");
    assert_eq!(after.count("journal_files_damaged"), 1, "{after:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_damaged_journal_replays_what_precedes_the_damage_and_is_kept() {
    let sets = frame_sets(&sim(), 60, 15, 1_000_000_000_000);
    let dir = tempfile::tempdir().unwrap();
    let config = learn_then_sigkill(dir.path(), &sets).await;
    let file = last_journal_file(&config);
    let mut bytes = std::fs::read(&file).unwrap();
    // Four fifths into the file: past the frame sets the first build's checkpoint covers.
    let mid = bytes.len() * 4 / 5;
    for b in &mut bytes[mid - 16..mid + 16] {
        *b ^= 0x5A;
    }
    std::fs::write(&file, &bytes).unwrap();
    let checkpointed = vrm_core::roadmap::Roadmap::load(&config.roadmap.file).unwrap().len();
    let (after, rm) = restart_and_close(&config).await;
    assert_nodes_are_the_published(&rm, &sets);
    assert!(rm.len() > checkpointed && rm.len() < 60, "{} nodes, {checkpointed} checkpointed: {after:?}", rm.len());
    assert_eq!(after.count("journal_files_damaged"), 1, "{after:?}");
    assert!(after.last_errors.iter().any(|e| e.contains("unreadable from frame set")), "{:?}", after.last_errors);
    eprintln!("crash matrix | damaged at 4/5 of the last file | journaled before 60 | back after {} | checkpointed {checkpointed}", rm.len());
    let aside = file.with_extension("mcap.damaged");
    assert_eq!(std::fs::read(&aside).unwrap(), bytes, "the damaged file is kept as it was");
}

/// A tmpfs of a few MB mounted on a temporary directory, unmounted when dropped (`None` where
/// this process may not mount, e.g. not root).
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(bytes: u64) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self { dir })
    }

    fn path(&self) -> &std::path::Path {
        self.dir.path()
    }

    /// Writes `filler` until the disk is full.
    fn fill(&self, filler: &std::path::Path) {
        use std::io::Write as _;
        let mut f = std::fs::File::create(filler).unwrap();
        for size in [1 << 20, 4096, 1] {
            let block = vec![0u8; size];
            while f.write_all(&block).is_ok() {}
        }
        let _ = f.sync_all();
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_full_disk_is_reported_plans_go_on_and_nothing_journaled_is_lost() {
    let Some(disk) = SmallDisk::mount(16 << 20) else {
        say_skipped("a_full_disk_is_reported_plans_go_on_and_nothing_journaled_is_lost: cannot mount a tmpfs here (needs root or CAP_SYS_ADMIN)");
        return;
    };
    let sets = frame_sets(&sim(), 70, 16, 1_000_000_000_000);
    let port = port();
    let mut config = matrix_config(port, &disk.path().join("arm1.vrm"));
    config.roadmap.checkpoint_every_sets = 1000;
    let service = VrmService::start(config.clone()).await.unwrap();
    let robot = client(port, &[]).await.unwrap();
    let waiting = |what: &'static str, cond: fn(&Status) -> bool| {
        let service = &service;
        async move {
            let start = std::time::Instant::now();
            loop {
                let s = service.status();
                if cond(&s) {
                    return s;
                }
                assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}: {s:?}");
                tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            }
        }
    };
    publish_sets(&robot, &sets[..40]).await;
    waiting("40 learned", |s| s.nodes == 40 && s.count("checkpoints") == 1).await;

    // The disk fills up: 20 frame sets arrive that cannot be journaled.
    let filler = disk.path().join("filler");
    disk.fill(&filler);
    publish_sets(&robot, &sets[40..60]).await;
    let full = waiting("20 more frame sets taken", |s| {
        s.count("frame_sets_journaled") + s.count("frame_sets_not_journaled") == 60
    })
    .await;
    assert!(full.count("frame_sets_not_journaled") >= 19, "{full:?}");
    assert!(full.last_errors.iter().any(|e| e.contains("No space left on device")), "{:?}", full.last_errors);
    let journaled_while_full = full.count("frame_sets_journaled") - 40;
    assert_eq!(full.nodes as u64, 40 + journaled_while_full, "only journaled frame sets are learned: {full:?}");
    // Plans are still answered.
    let replies = plan(&robot, node_request(0, 1)).await;
    assert_eq!(replies.len(), 1, "{replies:?}");
    assert!(replies[0].is_ok(), "{replies:?}");

    // Space again: journaling (in a new file) and learning go on.
    std::fs::remove_file(&filler).unwrap();
    publish_sets(&robot, &sets[60..]).await;
    let end =
        waiting("10 more journaled", |s| s.count("frame_sets_journaled") + s.count("frame_sets_not_journaled") == 70)
            .await;
    assert_eq!(end.count("frame_sets_journaled"), 50 + journaled_while_full, "{end:?}");
    let expected: Vec<_> = sets[..40 + journaled_while_full as usize].iter().chain(&sets[60..]).cloned().collect();
    // The journal holds every frame set it counted, equal to what was published.
    let journal = vrm_zenoh::journal::Journal::open(&config.journal_dir()).unwrap();
    let replay = journal.replay(40, &config.journal_read_options()).unwrap();
    assert!(replay.damage.is_empty(), "{:?}", replay.damage);
    let journaled: Vec<_> = replay.sets.into_iter().map(|(_, fs)| fs).collect();
    assert_eq!(journaled.len(), expected.len() - 40);
    for (got, want) in journaled.iter().zip(&expected[40..]) {
        assert_eq!(got.time_ns, want.time_ns);
        assert_eq!(got.views[0].image, want.views[0].image);
        assert_eq!(got.joints, want.joints);
    }
    robot.close().await.unwrap();
    service.close().await.unwrap();
    let (_, rm) = restart_and_close(&config).await;
    assert_nodes_are(&rm, &expected);
    eprintln!(
        "crash matrix | full disk | journaled {} of 70 ({journaled_while_full} of the 20 while full) | back after {}",
        end.count("frame_sets_journaled"),
        rm.len()
    );
}
