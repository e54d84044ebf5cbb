//! Real-time scheduling for the EGM cycle: the thread that answers the controller runs under
//! `SCHED_FIFO` while a session lasts, so that other work on the PC (a build, the model fits of
//! another process) cannot deschedule it past the controller's deadline. A reply that misses the
//! cycle is not harmless: the controller holds its last reference, speed feedforward included,
//! and a held step of an identification PRBS is a millimetre-sized kick.
//!
//! Opt-in (`[link] realtime_priority`): on a virtual machine it can make things worse (see
//! `EgmConfig::realtime_priority`'s default). Asking needs the privilege (root, `CAP_SYS_NICE`,
//! or an `rtprio` limit in `/etc/security/limits.conf`); without it the cycle runs at normal
//! priority and the trial says so (`egm_realtime` = 0 in its diagnostics).

/// The calling thread under `SCHED_FIFO` until dropped, then back to its previous policy.
pub struct Realtime {
    #[cfg(unix)]
    previous: Option<(
        thread_priority::unix::ThreadSchedulePolicy,
        thread_priority::ThreadPriority,
    )>,
}

impl Realtime {
    /// Moves the calling thread to `SCHED_FIFO` at `priority` (1–99; 0 asks for nothing).
    /// Whether it took: [`Realtime::active`].
    pub fn enter(priority: u8) -> Self {
        #[cfg(unix)]
        {
            use thread_priority::unix::{
                RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
                thread_schedule_policy,
            };
            use thread_priority::{ThreadPriority, ThreadPriorityValue, get_current_thread_priority};
            let Ok(value) = ThreadPriorityValue::try_from(priority.min(99)) else {
                return Self { previous: None };
            };
            if priority == 0 {
                return Self { previous: None };
            }
            let (Ok(policy), Ok(before)) = (thread_schedule_policy(), get_current_thread_priority()) else {
                return Self { previous: None };
            };
            let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
            let took = set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Crossplatform(value), fifo);
            Self {
                previous: took.is_ok().then_some((policy, before)),
            }
        }
        #[cfg(not(unix))]
        {
            let _ = priority;
            Self {}
        }
    }

    /// Whether the thread runs under `SCHED_FIFO` now.
    pub fn active(&self) -> bool {
        #[cfg(unix)]
        {
            self.previous.is_some()
        }
        #[cfg(not(unix))]
        {
            false
        }
    }
}

impl Drop for Realtime {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some((policy, priority)) = self.previous.take() {
            use thread_priority::unix::{set_thread_priority_and_policy, thread_native_id};
            let _ = set_thread_priority_and_policy(thread_native_id(), priority, policy);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_previous_policy_is_back_after_the_session() {
        #[cfg(unix)]
        {
            use thread_priority::unix::thread_schedule_policy;
            let before = thread_schedule_policy().unwrap();
            {
                let rt = Realtime::enter(10);
                if rt.active() {
                    assert_ne!(thread_schedule_policy().unwrap(), before);
                }
            }
            assert_eq!(thread_schedule_policy().unwrap(), before);
            assert!(!Realtime::enter(0).active(), "0 asks for nothing");
        }
    }
}
