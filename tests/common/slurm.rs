//! A one-node Slurm for tests, all of it private to one temporary folder:
//! munged on its own socket and key, slurmctld and slurmd on free
//! non-default ports with their state, spool, logs and PID files there.
//! Everything is stopped by the PIDs it wrote when the guard drops, also
//! when a test fails. Needs root (slurmd runs the jobs as their user) and
//! Debian's `slurm-wlm` and `munge`, which it installs if missing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

pub struct Slurm {
    dir: tempfile::TempDir,
    pid_files: Vec<PathBuf>,
}

fn run(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A port no other test gets (see `ports`): two probes of port 0 in a row
/// may both return the same ephemeral port, and anyone's outgoing
/// connection may take it before slurmctld binds it.
fn free_port() -> u16 {
    super::ports::free()
}

fn short_hostname() -> String {
    let out = Command::new("hostname").arg("-s").output().expect("hostname");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

impl Slurm {
    pub fn start() -> Slurm {
        let repo = super::fgfs::repo();
        let status = Command::new("bash")
            .arg(repo.join(".ci/apt-install"))
            .args(["slurm-wlm", "munge"])
            .status()
            .expect("run .ci/apt-install");
        assert!(status.success(), "installing slurm-wlm and munge failed");
        let dir = tempfile::Builder::new().prefix("aar-hil-slurm-").tempdir().unwrap();
        let d = dir.path().to_path_buf();
        let d = d.as_path();
        for sub in ["state", "spool", "log"] {
            std::fs::create_dir_all(d.join(sub)).unwrap();
        }
        // munge: a key of its own, 1024 random bytes, readable by root only.
        let key = d.join("munge.key");
        run(Command::new("dd")
            .args(["if=/dev/urandom", "bs=1024", "count=1", "status=none"])
            .arg(format!("of={}", key.display())));
        std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o400)).unwrap();
        let socket = d.join("munge.socket");
        let mut s = Slurm { dir, pid_files: vec![d.join("munged.pid")] };
        run(Command::new("/usr/sbin/munged")
            .arg("--force")
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--pid-file={}", d.join("munged.pid").display()))
            .arg(format!("--log-file={}", d.join("log/munged.log").display()))
            .arg(format!("--seed-file={}", d.join("munged.seed").display())));
        let host = short_hostname();
        let conf = format!(
            "ClusterName=aarhil\n\
             SlurmctldHost={host}\n\
             SlurmctldPort={ctld}\n\
             SlurmdPort={slurmd}\n\
             AuthType=auth/munge\n\
             CredType=cred/munge\n\
             AuthInfo=socket={socket}\n\
             StateSaveLocation={d}/state\n\
             SlurmdSpoolDir={d}/spool\n\
             SlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldLogFile={d}/log/slurmctld.log\n\
             SlurmdLogFile={d}/log/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             MpiDefault=none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             SlurmUser=root\n\
             ReturnToService=2\n\
             NodeName={host} CPUs=2 State=UNKNOWN\n\
             PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            ctld = free_port(),
            slurmd = free_port(),
            socket = socket.display(),
            d = d.display(),
        );
        let conf_path = d.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        s.pid_files.push(d.join("slurmctld.pid"));
        run(Command::new("/usr/sbin/slurmctld").arg("-f").arg(&conf_path).env("SLURM_CONF", &conf_path));
        s.pid_files.push(d.join("slurmd.pid"));
        run(Command::new("/usr/sbin/slurmd").arg("-f").arg(&conf_path).env("SLURM_CONF", &conf_path));
        // Bounded: the node is idle within a few seconds when all is well.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let out = s.command("sinfo").args(["-h", "-o", "%T"]).output().unwrap();
            let state = String::from_utf8_lossy(&out.stdout).trim().to_string();
            if state == "idle" {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "the Slurm node is {state:?} after 30 s; logs in {}",
                d.display()
            );
            std::thread::sleep(Duration::from_millis(300));
        }
        s
    }

    /// A Slurm client command (`sbatch`, `squeue`, …) talking to this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", self.conf());
        c
    }

    pub fn conf(&self) -> PathBuf {
        self.dir.path().join("slurm.conf")
    }

    pub fn dir(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        // slurmd, slurmctld, then munged: by the PIDs they wrote.
        for pid_file in self.pid_files.iter().rev() {
            let Ok(text) = std::fs::read_to_string(pid_file) else { continue };
            let Ok(pid) = text.trim().parse::<i32>() else { continue };
            let _ = Command::new("kill").arg(pid.to_string()).status();
            let deadline = Instant::now() + Duration::from_secs(5);
            while Path::new(&format!("/proc/{pid}")).exists() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}
