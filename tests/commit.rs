//! The atomic commit under hostile conditions: a bake killed at any instant, stopped by
//! Ctrl-C, refused by an immutable directory or a full filesystem, or handed symlinks and
//! its own inputs, leaves the output directory holding one complete bake, never a mix.
//!
//! The check of "one complete bake" here is the test's own: bake.json parsed, every file it
//! lists hashed with BLAKE3, and nothing else in the directory but the files the test put
//! there itself.

mod common;
use common::fixture;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn iblbake() -> Command {
    Command::new(env!("CARGO_BIN_EXE_iblbake"))
}

/// Whether tests that need root powers (mount, chattr) must run: under CI they may not skip.
/// The paths every file entry of bake.json in `dir` names, with its BLAKE3.
fn listed(m: &serde_json::Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut take = |files: &serde_json::Value| {
        for f in files.as_array().into_iter().flatten() {
            out.push((
                f["path"].as_str().unwrap().to_string(),
                f["blake3"].as_str().unwrap().to_string(),
            ));
        }
    };
    for p in m["products"].as_object().unwrap().values() {
        take(&p["files"]);
    }
    take(&m["sun"]["files"]);
    take(&m["profile_files"]);
    out
}

/// Checks that `dir` holds exactly one complete bake plus the `foreign` names: the bake's
/// cache key, or what is wrong.
fn verify(dir: &Path, foreign: &[&str]) -> Result<String, String> {
    let text = std::fs::read(dir.join("bake.json")).map_err(|e| format!("bake.json: {e}"))?;
    let m: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| format!("bake.json: {e}"))?;
    let mut expected: BTreeSet<String> = foreign.iter().map(|s| s.to_string()).collect();
    expected.insert("bake.json".into());
    for (name, hash) in listed(&m) {
        let bytes = std::fs::read(dir.join(&name)).map_err(|e| format!("{name}: {e}"))?;
        if blake3::hash(&bytes).to_hex().as_str() != hash {
            return Err(format!("{name}: not the file bake.json lists"));
        }
        expected.insert(name);
    }
    let present: BTreeSet<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    if present != expected {
        return Err(format!(
            "entries not of this bake: {:?}; missing: {:?}",
            present.difference(&expected).collect::<Vec<_>>(),
            expected.difference(&present).collect::<Vec<_>>()
        ));
    }
    Ok(m["cache_key"].as_str().unwrap().to_string())
}

/// Staged directories a bake into `out` left beside it.
fn leftovers(out: &Path) -> Vec<PathBuf> {
    let prefix = format!(".{}.iblbake-", out.file_name().unwrap().to_string_lossy());
    std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect()
}

/// A bake of `--format both --layout faces` (80 files), small and quick, into `out`; each
/// `exposure` makes other outputs and another cache key.
fn faces_bake(out: &Path, exposure: impl Into<Exposure>) -> Command {
    let mut c = iblbake();
    c.args(["bake", fixture("sunrise.exr").to_str().unwrap(), "-o"])
        .arg(out)
        .args([
            "--format", "both", "--layout", "faces", "--size", "32", "--force",
        ])
        .args(["--lut-size", "32", "--quality", "draft"]);
    c.args(["--exposure", &exposure.into().0.to_string()]);
    c.stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

/// An exposure in EV: `false` is 0, `true` 1, a count `i` is `i / 1000`.
struct Exposure(f64);

impl From<bool> for Exposure {
    fn from(b: bool) -> Self {
        Exposure(if b { 1.0 } else { 0.0 })
    }
}

impl From<usize> for Exposure {
    fn from(i: usize) -> Self {
        Exposure(i as f64 / 1000.0)
    }
}

fn run_ok(mut c: Command) {
    let o = c.stderr(std::process::Stdio::piped()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn median_seconds(mut f: impl FnMut(), n: usize) -> f64 {
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[n / 2]
}

/// Puts the test's own files in `out`: a file and a directory iblbake did not write.
fn add_foreign(out: &Path) {
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    std::fs::create_dir_all(out.join("textures")).unwrap();
    std::fs::write(out.join("textures/albedo.txt"), b"also mine").unwrap();
}

/// The foreign directory is in `out`, or (killed between the swap and its move) in exactly
/// one leftover that the next bake moves back.
fn foreign_kept(out: &Path) -> Result<(), String> {
    if std::fs::read(out.join("notes.txt")).ok().as_deref() != Some(b"mine") {
        return Err("notes.txt lost".into());
    }
    let homes: Vec<PathBuf> = std::iter::once(out.to_path_buf())
        .chain(leftovers(out))
        .filter(|d| {
            std::fs::read(d.join("textures/albedo.txt")).ok().as_deref() == Some(b"also mine")
        })
        .collect();
    if homes.len() != 1 {
        return Err(format!("textures/ found in {homes:?}"));
    }
    Ok(())
}

#[test]
fn two_hundred_sigkills_over_a_faces_bake_always_leave_one_complete_bake() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    run_ok(faces_bake(&out, false));
    add_foreign(&out);
    let foreign = ["notes.txt", "textures"];
    let mut key = verify(&out, &foreign).unwrap();
    // A kill between the swap and the foreign directory's move leaves it aside (checked by
    // `foreign_kept`): the bake itself must verify either way.
    let verify =
        |out: &Path, foreign: &[&str]| verify(out, foreign).or_else(|_| verify(out, &foreign[..1]));
    // The duration of a whole run, the commit included.
    let mut alt = true;
    let d = median_seconds(
        || {
            run_ok(faces_bake(&out, alt));
            alt = !alt;
        },
        3,
    );
    key = verify(&out, &foreign).map_or(key, |k| k);
    let kills = 200;
    let (mut before_commit, mut after_commit) = (0, 0);
    for i in 0..kills {
        // Instants spread evenly over 1.5 times the run, each kill in a fresh order (a run
        // under the kill loop can be slower than the median: over 1.1 times, once only 8 of
        // 200 kills came after the commit).
        let at = d * 1.5 * ((i * 7919 % kills) as f64 + 0.5) / kills as f64;
        let mut child: Child = faces_bake(&out, i + 1).spawn().unwrap();
        std::thread::sleep(Duration::from_secs_f64(at));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let now = verify(&out, &foreign)
            .unwrap_or_else(|e| panic!("kill {i} at {:.1} ms: {e}", at * 1e3));
        foreign_kept(&out).unwrap_or_else(|e| panic!("kill {i} at {:.1} ms: {e}", at * 1e3));
        if now == key {
            before_commit += 1;
        } else {
            after_commit += 1;
        }
        key = now;
    }
    println!(
        "{kills} kills over {:.0} ms: {before_commit} before the commit, {after_commit} after",
        d * 1e3
    );
    // The instants straddle the commit: both outcomes occur often.
    assert!(
        before_commit >= 40 && after_commit >= 10,
        "{before_commit} / {after_commit}"
    );
    // The next bake cleans every leftover and moves the foreign directory back.
    run_ok(faces_bake(&out, false));
    verify(&out, &foreign).unwrap();
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());
    assert_eq!(
        std::fs::read(out.join("textures/albedo.txt")).unwrap(),
        b"also mine"
    );
}

#[test]
fn ctrl_c_stops_a_bake_and_leaves_the_earlier_one_intact_with_no_leftover() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    run_ok(faces_bake(&out, false));
    let d = median_seconds(|| run_ok(faces_bake(&out, false)), 3);
    let mut stopped = 0;
    for i in 0..20 {
        let key = verify(&out, &[]).unwrap();
        let mut child = faces_bake(&out, i + 1).spawn().unwrap();
        std::thread::sleep(Duration::from_secs_f64(d * (i as f64 + 0.5) / 20.0));
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        let status = child.wait().unwrap();
        let now = verify(&out, &[]).unwrap();
        match status.code() {
            Some(0) => assert_ne!(now, key, "exit 0 without a new bake"),
            Some(130) => {
                stopped += 1;
                assert_eq!(now, key, "a stopped bake changed the directory");
                assert_eq!(
                    leftovers(&out),
                    Vec::<PathBuf>::new(),
                    "a stopped bake left files"
                );
            }
            // A SIGINT before the bake has installed its handler ends it by the signal's
            // default action: stopped all the same, and it must leave the same nothing.
            None if std::os::unix::process::ExitStatusExt::signal(&status) == Some(2) => {
                assert_eq!(now, key, "a bake killed by SIGINT changed the directory");
                assert_eq!(
                    leftovers(&out),
                    Vec::<PathBuf>::new(),
                    "a bake killed by SIGINT left files"
                );
            }
            other => panic!("SIGINT at step {i}: status {other:?}"),
        }
    }
    assert!(
        stopped >= 5,
        "only {stopped} of 20 SIGINTs came before the commit"
    );
}

/// Runs a command for the test's set-up, reporting whether it worked.
fn sh(cmd: &str, args: &[&str]) -> bool {
    Command::new(cmd)
        .args(args)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn an_immutable_output_directory_fails_the_commit_and_keeps_the_earlier_bake() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    run_ok(faces_bake(&out, false));
    let key = verify(&out, &[]).unwrap();
    if !sh("chattr", &["+i", out.to_str().unwrap()]) {
        common::skip(
            "commit: chattr +i",
            "chattr +i is not available here (needs root and a filesystem with flags)",
        );
        return;
    }
    let o = faces_bake(&out, true)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    sh("chattr", &["-i", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(out.to_str().unwrap()), "{err}");
    assert_eq!(verify(&out, &[]).unwrap(), key);
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());

    // An immutable file of the earlier bake: the new bake commits whole; the earlier one
    // cannot be removed and stays aside, out of the target, until the flag is lifted.
    let f = out.join("sh9.rs");
    assert!(sh("chattr", &["+i", f.to_str().unwrap()]));
    run_ok(faces_bake(&out, true));
    let left = leftovers(&out);
    let new_key = verify(&out, &[]).unwrap();
    assert_ne!(new_key, key);
    assert_eq!(left.len(), 1, "{left:?}");
    assert!(sh(
        "chattr",
        &["-i", left[0].join("sh9.rs").to_str().unwrap()]
    ));
    run_ok(faces_bake(&out, false));
    verify(&out, &[]).unwrap();
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());
}

/// A tmpfs of `kib` KiB mounted at `at`, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, kib: u64) -> Option<Tmpfs> {
        std::fs::create_dir_all(at).unwrap();
        let size = format!("size={kib}k");
        sh(
            "mount",
            &["-t", "tmpfs", "-o", &size, "tmpfs", at.to_str().unwrap()],
        )
        .then(|| Tmpfs(at.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        sh("umount", &[self.0.to_str().unwrap()]);
    }
}

fn du(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum()
}

#[test]
fn a_full_filesystem_fails_the_bake_in_one_line_and_keeps_the_earlier_one() {
    let root = tempfile::tempdir().unwrap();
    // The bake's size, measured on the ordinary disk.
    let probe = root.path().join("probe");
    run_ok(faces_bake(&probe, false));
    let bytes = du(&probe);
    // Room for one bake and a half (tmpfs counts whole pages: a margin of a page a file).
    let kib = (bytes * 3 / 2) / 1024 + 4 * 90;
    let Some(fs) = Tmpfs::mount(&root.path().join("mnt"), kib) else {
        common::skip(
            "commit: full tmpfs",
            "cannot mount a tmpfs here (needs root)",
        );
        return;
    };
    let out = fs.0.join("out");
    run_ok(faces_bake(&out, false));
    let key = verify(&out, &[]).unwrap();
    for alt in [true, false, true] {
        let o = faces_bake(&out, alt)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("No space left"), "{err}");
        assert_eq!(verify(&out, &[]).unwrap(), key, "the earlier bake changed");
        // Nothing leaks: the next bake is refused for space, not for leftovers.
        let names: Vec<_> = std::fs::read_dir(&fs.0)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out")]);
    }
    // A smaller bake fits beside the earlier one, and replaces it.
    let o = iblbake()
        .args(["bake", fixture("sunrise.exr").to_str().unwrap(), "-o"])
        .arg(&out)
        .args(["--products", "sh9"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(verify(&out, &[]).unwrap(), key);
}

#[test]
fn planted_symlinks_are_replaced_never_written_through() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let victim = root.path().join("victim.txt");
    std::fs::write(&victim, b"precious").unwrap();
    let victim_dir = root.path().join("victim_dir");
    std::fs::create_dir(&victim_dir).unwrap();
    std::fs::write(victim_dir.join("f"), b"precious").unwrap();
    // Links where outputs go, and one named like a staged directory beside the target.
    for name in ["skybox.ktx2", "bake.json", "sh9.rs"] {
        std::os::unix::fs::symlink(&victim, out.join(name)).unwrap();
    }
    std::os::unix::fs::symlink(&victim_dir, root.path().join(".out.iblbake-AAAAAA")).unwrap();
    run_ok(faces_bake(&out, false));
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    assert_eq!(std::fs::read(victim_dir.join("f")).unwrap(), b"precious");
    for name in ["skybox.ktx2", "bake.json", "sh9.rs"] {
        let m = std::fs::symlink_metadata(out.join(name)).unwrap();
        assert!(m.file_type().is_file(), "{name} is still a link");
    }
    verify(&out, &[]).unwrap();
}

#[test]
fn stale_files_of_an_earlier_bake_are_removed_and_foreign_ones_kept() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    run_ok(faces_bake(&out, false));
    add_foreign(&out);
    // A bake of one product: every face file of the earlier bake goes, the foreign ones stay.
    let o = iblbake()
        .args(["bake", fixture("sunrise.exr").to_str().unwrap(), "-o"])
        .arg(&out)
        .args(["--products", "sh9"])
        .output()
        .unwrap();
    assert!(o.status.success());
    verify(&out, &["notes.txt", "textures"]).unwrap();
    foreign_kept(&out).unwrap();
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());
}

#[test]
fn a_face_input_inside_the_output_directory_is_neither_overwritten_nor_removed() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    run_ok(faces_bake(&out, false));
    let key = verify(&out, &[]).unwrap();
    // The earlier bake's own faces as the input: a KTX2 bake would remove them, a faces
    // bake overwrite them.
    let pattern = out.join("skybox_mip0_{face}.exr");
    for extra in [&[][..], &["--format", "exr", "--layout", "faces"][..]] {
        let o = iblbake()
            .args(["bake", pattern.to_str().unwrap(), "-o"])
            .arg(&out)
            .args(["--size", "32", "--force"])
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("its own input"), "{err}");
        assert_eq!(verify(&out, &[]).unwrap(), key);
    }
}
