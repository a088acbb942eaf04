//! The command lines as a shell user meets them: output into a pipe that is already closed (`|
//! head -1` once head has its line) ends a binary quietly, as it ends `cat`, not with a panic.

use marq_e2e::bin;
use std::process::{Command, Stdio};

#[test]
fn a_closed_pipe_ends_every_binary_quietly() {
    for exe in ["sim", "autopilot", "sil", "policy"] {
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let out = Command::new(bin(exe))
            .arg("--help")
            .stdout(Stdio::from(writer))
            .stderr(Stdio::piped())
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{exe}: {err}");
        assert_ne!(out.status.code(), Some(101), "{exe}: {err}");
    }
}
