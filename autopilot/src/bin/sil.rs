//! `sil`: starts `sim` and `autopilot` as two processes wired over UDP (the one-command demo).

fn main() -> std::process::ExitCode {
    eprintln!("sil: the two-process SIL demo is not yet available (MAVLink SIL issue); see README");
    std::process::ExitCode::from(1)
}
