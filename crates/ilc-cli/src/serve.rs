//! `ilc serve --egm`: the simulated EGM controller around the simulated Gantry-Tau, on real
//! UDP, for an adapter in another process (or on another machine, with `--allow-remote`).

use gantry_tau::cases::Setup;
use gantry_tau::egm;
use ilc_core::InjectionPoint;
use ilc_egm::{Disconnect, Faults, LoopLaw, ServerConfig, SimController};
use std::net::SocketAddr;
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

/// What `ilc serve` was asked for.
pub struct Serve {
    pub to: SocketAddr,
    pub sensor_stream: Option<SocketAddr>,
    pub bind: SocketAddr,
    pub allow_remote: bool,
    pub joint: bool,
    pub seed: u64,
    pub sessions: Option<usize>,
    pub faults: Faults,
}

/// Parses `SESSION:CYCLE:SECONDS`.
pub fn parse_disconnect(s: &str) -> Result<Disconnect, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [session, cycle, seconds] = parts[..] else {
        return Err(format!("--disconnect takes SESSION:CYCLE:SECONDS, got `{s}`"));
    };
    Ok(Disconnect {
        session: session.parse().map_err(|e| format!("--disconnect session: {e}"))?,
        cycle: cycle.parse().map_err(|e| format!("--disconnect cycle: {e}"))?,
        seconds: seconds.parse().map_err(|e| format!("--disconnect seconds: {e}"))?,
    })
}

/// Runs the controller until `sessions` have run (forever without), printing each session.
pub fn serve(s: Serve) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let setup = Setup::default();
    let injection = if s.joint {
        InjectionPoint::MotorReference
    } else {
        InjectionPoint::ToolReference
    };
    let model = egm::controller(&setup, s.seed, LoopLaw::default())?;
    let mut cfg = ServerConfig::new(s.to, injection, egm::start(&setup, injection)?, setup.path.len());
    cfg.bind = s.bind;
    cfg.allow_remote = s.allow_remote;
    cfg.sensor_stream = s.sensor_stream;
    cfg.max_sessions = s.sessions;
    cfg.faults = s.faults;
    cfg.seed = s.seed;
    let controller = SimController::new(model, cfg)?;
    println!(
        "simulated EGM controller ({}) sending to {}, sensor stream {:?}, {} cycles of 4 ms per session",
        if s.joint { "EGMRunJoint" } else { "EGMRunPose" },
        s.to,
        s.sensor_stream,
        setup.path.len()
    );
    let stop = AtomicBool::new(false);
    let truth = Mutex::new(Vec::new());
    std::thread::scope(|scope| -> Result<(), Box<dyn std::error::Error>> {
        let server = scope.spawn(|| controller.serve(&stop, &truth));
        let mut shown = 0;
        while !server.is_finished() {
            std::thread::sleep(std::time::Duration::from_millis(100));
            let t = truth.lock().map(|t| t.clone()).unwrap_or_default();
            for session in &t[shown..] {
                println!(
                    "session {}: {} cycles, {}, {} cycles without a reply",
                    session.session,
                    session.data.measured.len(),
                    if session.completed { "completed" } else { "ended early" },
                    session.missed_replies
                );
            }
            shown = t.len();
        }
        server.join().map_err(|_| "the controller thread panicked")??;
        Ok(())
    })?;
    Ok(ExitCode::SUCCESS)
}
