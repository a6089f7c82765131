//! The `bdpm` binary on a closed standard output (`bdpm check NAME | head -1`): it must end
//! quietly with status 0, not panic in `println!` on the broken pipe.

use std::process::{Command, Stdio};

#[test]
fn check_into_a_closed_pipe_exits_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bdpm"))
        .args(["check", "cornell"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn bdpm");
    // Close the read end at once (before the scene is resolved and anything is written), as
    // `head` does once it has what it wants: the first write then fails with EPIPE.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    assert!(
        out.status.success(),
        "status {:?}, stderr: {stderr}",
        out.status
    );
}
