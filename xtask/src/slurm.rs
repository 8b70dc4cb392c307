//! `cargo xtask slurm` (not part of `cargo xtask test`: it installs packages and starts
//! daemons): a batch on a real one-node Slurm cluster. Installs Debian's `slurm-wlm` and
//! `munge` when `sbatch` is missing, starts `munged`, `slurmctld -D` and `slurmd -D` on
//! localhost with a minimal configuration under `target/slurm/` (proctrack/linuxproc,
//! task/none, no accounting), submits `pipelines/slurm/bake.sbatch` as an `sbatch --array`
//! of three shards of a four-job manifest, waits, merges the shard summaries with
//! `iblbake batch --merge`, and checks every output file is byte-identical to a
//! single-machine batch of the same manifest (bake.json but for its `timings_ms`).

use crate::root;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Daemons started here, stopped when dropped (`munged`, which `runuser` leaves running
/// on its own, by name: it is only started here when none was running).
struct Daemons(Vec<Child>, bool);

impl Drop for Daemons {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
        if self.1 {
            let _ = Command::new("pkill").args(["-x", "munged"]).status();
        }
    }
}

fn sh(what: &str, cmd: &mut Command) -> Result<String, String> {
    let o = cmd
        .output()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "{what} failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(String::from_utf8_lossy(&o.stdout).into_owned())
}

fn install() -> Result<(), String> {
    if Command::new("sbatch").arg("--version").output().is_ok() {
        return Ok(());
    }
    crate::apt_install(&["slurm-wlm", "munge"])
}

fn start_munge() -> Result<Option<Child>, String> {
    if Command::new("munge")
        .arg("-n")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        return Ok(None); // already running
    }
    for d in [
        "/run/munge",
        "/var/lib/munge",
        "/var/log/munge",
        "/etc/munge",
    ] {
        std::fs::create_dir_all(d).map_err(|e| format!("{d}: {e}"))?;
        sh(
            "chown munge",
            Command::new("chown").args(["munge:munge", d]),
        )?;
    }
    if !Path::new("/etc/munge/munge.key").exists() {
        sh(
            "mungekey --create",
            Command::new("mungekey").arg("--create"),
        )?;
        sh(
            "chown munge.key",
            Command::new("chown").args(["munge:munge", "/etc/munge/munge.key"]),
        )?;
    }
    let child = Command::new("runuser")
        .args(["-u", "munge", "--", "munged", "--foreground"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("munged: {e}"))?;
    wait_for("munged", Duration::from_secs(20), || {
        Command::new("munge")
            .arg("-n")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })?;
    Ok(Some(child))
}

fn wait_for(what: &str, limit: Duration, mut ok: impl FnMut() -> bool) -> Result<(), String> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if ok() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    Err(format!("{what} did not come up in {} s", limit.as_secs()))
}

fn write_conf(dir: &Path, host: &str) -> Result<PathBuf, String> {
    let state = dir.join("state");
    let spool = dir.join("spool");
    for d in [&state, &spool] {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let conf = format!(
        "ClusterName=iblbake\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\n\
         AuthType=auth/munge\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
         SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nMpiDefault=none\n\
         JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
         ReturnToService=2\nStateSaveLocation={}\nSlurmdSpoolDir={}\n\
         SlurmctldPidFile={}/slurmctld.pid\nSlurmdPidFile={}/slurmd.pid\n\
         SlurmctldLogFile={}/slurmctld.log\nSlurmdLogFile={}/slurmd.log\n\
         NodeName={host} CPUs={cpus} State=UNKNOWN\n\
         PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
        state.display(),
        spool.display(),
        dir.display(),
        dir.display(),
        dir.display(),
        dir.display(),
    );
    let path = dir.join("slurm.conf");
    std::fs::write(&path, conf).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

fn manifest(dir: &Path) -> Result<PathBuf, String> {
    let fx = |n: &str| root().join("fixtures").join(n).display().to_string();
    let text = format!(
        "[defaults]\nsize = 32\nirradiance_size = 8\nlut_size = 16\n\n\
         [[job]]\ninput = \"{}\"\nout = \"out/sunrise\"\n\n\
         [[job]]\ninput = \"{}\"\nout = \"out/interior\"\nquality = \"draft\"\n\n\
         [[job]]\ninput = \"{}\"\nout = \"out/studio\"\nformat = \"both\"\n\n\
         [[job]]\ninput = \"{}\"\nout = \"out/sunrise-bevy\"\nprofile = \"bevy\"\n",
        fx("sunrise.exr"),
        fx("interior.exr"),
        fx("studio.exr"),
        fx("sunrise.exr"),
    );
    let p = dir.join("pipeline.toml");
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(p)
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).expect("under dir").to_path_buf());
            }
        }
    }
    out.sort();
    out
}

fn without_timings(bytes: &[u8]) -> Result<serde_json::Value, String> {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
    if let Some(o) = v.as_object_mut() {
        o.remove("timings_ms");
    }
    Ok(v)
}

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask slurm".into());
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    crate::run_command(
        "cargo build --release --bin iblbake",
        Command::new(&cargo)
            .args(["build", "--release", "--bin", "iblbake"])
            .current_dir(root()),
    )?;
    let exe = root().join("target/release/iblbake");
    install()?;
    let work = root().join("target/slurm");
    let _ = std::fs::remove_dir_all(&work);
    let (etc, cluster, single) = (work.join("etc"), work.join("cluster"), work.join("single"));
    for d in [&etc, &cluster, &single] {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let host = sh("hostname -s", Command::new("hostname").arg("-s"))?
        .trim()
        .to_string();
    let conf = write_conf(&etc, &host)?;
    let mut daemons = Daemons(Vec::new(), false);
    if let Some(m) = start_munge()? {
        daemons.0.push(m);
        daemons.1 = true;
    }
    println!("==> slurmctld -D, slurmd -D ({})", conf.display());
    for d in ["slurmctld", "slurmd"] {
        daemons.0.push(
            Command::new(d)
                .arg("-D")
                .env("SLURM_CONF", &conf)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .map_err(|e| format!("{d}: {e}"))?,
        );
    }
    wait_for("the Slurm node", Duration::from_secs(60), || {
        Command::new("sinfo")
            .args(["-h", "-o", "%t"])
            .env("SLURM_CONF", &conf)
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("idle"))
    })?;

    let shards = 3;
    let m_cluster = manifest(&cluster)?;
    let summaries = cluster.join("summaries");
    let t = Instant::now();
    let out = sh(
        "sbatch --array --wait",
        Command::new("sbatch")
            .arg(format!("--array=0-{}", shards - 1))
            .arg("--wait")
            .arg(format!("--chdir={}", cluster.display()))
            .arg(root().join("pipelines/slurm/bake.sbatch"))
            .arg(&m_cluster)
            .arg(&summaries)
            .env("SLURM_CONF", &conf)
            .env("IBLBAKE", &exe),
    )?;
    println!(
        "{} ({shards} array tasks done in {:.1} s)",
        out.trim(),
        t.elapsed().as_secs_f64()
    );
    let logs: Vec<String> = files_under(&cluster)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "log"))
        .map(|p| std::fs::read_to_string(cluster.join(p)).unwrap_or_default())
        .collect();
    for l in &logs {
        for line in l.lines().filter(|l| l.starts_with("shard ")) {
            println!("  {line}");
        }
    }
    crate::run_command(
        "iblbake batch --merge",
        Command::new(&exe)
            .arg("batch")
            .arg(&m_cluster)
            .arg("--merge")
            .arg(&summaries),
    )?;
    let m_single = manifest(&single)?;
    crate::run_command(
        "the same batch on one machine",
        Command::new(&exe).arg("batch").arg(&m_single),
    )?;
    let (a, b) = (
        files_under(&cluster.join("out")),
        files_under(&single.join("out")),
    );
    if a != b || a.is_empty() {
        return Err(format!(
            "the cluster wrote {} files, one machine {}: {:?} vs {:?}",
            a.len(),
            b.len(),
            a,
            b
        ));
    }
    for f in &a {
        let (x, y) = (
            std::fs::read(cluster.join("out").join(f)).map_err(|e| e.to_string())?,
            std::fs::read(single.join("out").join(f)).map_err(|e| e.to_string())?,
        );
        let same = if f.file_name().is_some_and(|n| n == "bake.json") {
            without_timings(&x)? == without_timings(&y)?
        } else {
            x == y
        };
        if !same {
            return Err(format!(
                "{} differs between the cluster and one machine",
                f.display()
            ));
        }
    }
    println!(
        "slurm: {} files from {shards} array tasks byte-identical to a single-machine batch (bake.json but for timings_ms)",
        a.len()
    );
    drop(daemons);
    Ok(())
}
