MODULE ILC_EGM
    ! One iterative-learning trial per EGM session, for the `ilc` EGM adapter.
    ! Written by `ilc egm rapid` from robots/gantry-tau/egm/egm.toml: change that file and
    ! write this module again rather than editing the values below, so that the
    ! PC's design model and the controller keep the same loop.
    !
    ! Each pass of main: move to the trial's start (a fine point: the
    ! adapter refuses a session that does not start at rest there), stream
    ! the trial for its length, stop and hold, then pause while the PC learns.

    ! UDPUC transmission protocol that sends to the PC (SIO.cfg).
    CONST string ILC_DEVICE := "UCdevice";
    ! EGM cycle, ms (\SampleRate).
    CONST num ILC_SAMPLE_MS := 4;
    ! Low-pass of the EGM position loop, Hz (\LpFilter): overrides the configuration's.
    CONST num ILC_LPFILTER_HZ := 20;
    ! K of speed = K (pos_ref - pos) + speed_ref (\PosCorrGain), 1/s.
    CONST num ILC_POSCORRGAIN := 5;
    ! The trial: 1500 cycles.
    CONST num ILC_TRIAL_S := 6;
    ! Pause between sessions, s: the PC's learning update fits in it.
    CONST num ILC_PAUSE_S := 2;
    CONST num ILC_RAMP_IN_S := 0.05;
    CONST num ILC_MAX_POS_DEV := 1000;
    CONST num ILC_MAX_SPEED_DEV := 2000;
    ! The session ends by EGMStop after the trial; the controller times out after 1 s of silence.
    CONST num ILC_COMM_TIMEOUT_S := 1;
    ! Convergence is never waited for (\NoWaitCond): any band will do.
    CONST egm_minmax ILC_BAND := [-1, 1];
    CONST pose ILC_FRAME := [[0, 0, 0], [1, 0, 0, 0]];
    ! Where each trial starts: the path's first point, mm, in wobj0.
    CONST robtarget ILC_START := [[1362, -884, 550], [1, 0, 0, 0], [0, 0, 0, 0], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]];
    VAR egmident ilc_id;

    PROC main()
        WHILE TRUE DO
            ilc_trial;
            WaitTime ILC_PAUSE_S;
        ENDWHILE
    ENDPROC

    PROC ilc_trial()
        MoveL ILC_START, v100, fine, tool0 \WObj:=wobj0;
        EGMReset ilc_id;
        EGMGetId ilc_id;
        EGMSetupUC ROB_1, ilc_id, "default", ILC_DEVICE \Pose \CommTimeout:=ILC_COMM_TIMEOUT_S;
        EGMActPose ilc_id \Tool:=tool0 \WObj:=wobj0, ILC_FRAME, EGM_FRAME_WOBJ, ILC_FRAME, EGM_FRAME_WOBJ
            \x:=ILC_BAND \y:=ILC_BAND \z:=ILC_BAND \rx:=ILC_BAND \ry:=ILC_BAND \rz:=ILC_BAND
            \LpFilter:=ILC_LPFILTER_HZ \SampleRate:=ILC_SAMPLE_MS \MaxPosDeviation:=ILC_MAX_POS_DEV \MaxSpeedDeviation:=ILC_MAX_SPEED_DEV;
        EGMRunPose ilc_id, EGM_STOP_HOLD \NoWaitCond \x \y \z \RampInTime:=ILC_RAMP_IN_S \PosCorrGain:=ILC_POSCORRGAIN;
        WaitTime ILC_TRIAL_S;
        EGMStop ilc_id, EGM_STOP_HOLD;
    ENDPROC
ENDMODULE
