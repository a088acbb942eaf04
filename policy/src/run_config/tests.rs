use super::*;
use learn::ppo::Objectives;
use serde_json::json;

fn ppo(s: &Settings) -> &PpoConfig {
    match &s.algo {
        Algo::Mlp(p) => p,
        Algo::Lstm(r) => &r.ppo,
    }
}

#[test]
fn an_agent_alone_is_the_trainer_s_defaults() {
    for agent in ["baseline", "dist-err", "lstm", "ser", "ser-w0.25"] {
        let s = Settings::resolve(&json!({ "agent": agent })).unwrap();
        let run = Run::new(agent.parse().unwrap(), Profile::Physical);
        let d = agents::train_config(&run, DEFAULT_STEPS, 0, PathBuf::new(), false, false);
        let c = s.train_config(PathBuf::from("x"), Path::new("models/x"));
        assert_eq!(format!("{:?}", c.algo), format!("{:?}", d.algo), "{agent}");
        assert_eq!(c.card.reward, d.card.reward);
        assert_eq!(
            (s.envs, s.steps, s.seed),
            (agents::N_ENVS, DEFAULT_STEPS, 0)
        );
        let (e, r) = (s.env_config(), run.env());
        assert_eq!(
            (e.wind, e.start, e.goal, e.episode_steps),
            (r.wind, r.start, r.goal, r.episode_steps)
        );
    }
    let f = Settings::resolve(&json!({ "agent": "ser", "profile": "flight" })).unwrap();
    assert!(f.wind.is_none() && f.start.is_none() && f.run.task.is_none());
    assert_eq!(ppo(&f).target_kl, Some(agents::FLIGHT_TARGET_KL));
}

#[test]
fn the_paper_code_profile_runs_the_papers_one_env_and_its_card_trains_it_again() {
    for agent in ["dist-err", "lstm"] {
        let s = Settings::resolve(&json!({ "agent": agent, "profile": "paper-code" })).unwrap();
        let run = Run::new(agent.parse().unwrap(), Profile::PaperCode);
        let d = agents::train_config(&run, DEFAULT_STEPS, 0, PathBuf::new(), false, false);
        let c = s.train_config(PathBuf::from("x"), Path::new("models/paper-code/x"));
        assert_eq!(format!("{:?}", c.algo), format!("{:?}", d.algo), "{agent}");
        assert_eq!(s.envs, 1);
        let p = ppo(&s);
        assert_eq!((p.n_envs, p.bootstrap_timeouts), (1, false), "{agent}");
        if agent == "dist-err" {
            assert_eq!(p.n_steps, 2048, "SB3's rollout from one env");
        }
        let record = c.card.training.clone().unwrap();
        assert_eq!(record["profile"], "paper-code");
        let again = Settings::resolve(&record).unwrap();
        assert_eq!(format!("{:?}", again.algo), format!("{:?}", s.algo));
        assert_eq!(again.env_config().wind, s.env_config().wind);
        assert_eq!(again.run.profile, Profile::PaperCode);
    }
}

#[test]
fn every_knob_lands_in_the_learner_the_env_and_the_card() {
    let s = Settings::resolve(&json!({
        "agent": "ser-w0.50", "seed": 3, "steps": 4096, "envs": 16, "lambda": 30,
        "wind": "0.05,x", "episode_steps": 50, "start": [1, 0, 0],
        "ppo": { "learning_rate": 1e-4, "hidden": [32], "target_kl": 0.05 },
        "checkpoint_every": 0
    }))
    .unwrap();
    let p = ppo(&s);
    assert_eq!(
        (p.seed, p.n_envs, p.learning_rate, p.hidden.clone()),
        (3, 16, 1e-4, vec![32])
    );
    assert_eq!(p.target_kl, Some(0.05));
    // λ·w on the err objective, in the reward and in what the critic learns.
    assert_eq!(s.reward.err, 15.0);
    assert_eq!(
        p.objectives,
        Objectives::Vector {
            weights: [1.0, 15.0],
            pref_obs_index: None,
            normalized: false
        }
    );
    let e = s.env_config();
    assert_eq!(e.wind, Wind::Constant(Vector3::new(0.05, 0.0, 0.0)));
    assert_eq!(
        (e.episode_steps, e.start),
        (50, Vector3::new(1.0, 0.0, 0.0))
    );
    let envs = s.envs(None);
    assert_eq!(envs.len(), 16);
    assert!(envs.iter().all(|e| e.stepper().observer.preference == 0.5));
    let c = s.train_config(PathBuf::from("out.partial"), Path::new("out"));
    assert_eq!(c.checkpoint_every, 0);
    assert_eq!(c.card.reward.err, 15.0);
    let rec = c.card.training.clone().unwrap();
    assert_eq!(rec["envs"], 16);
    assert_eq!(rec["ppo"]["learning_rate"], json!(1e-4));
    assert_eq!(rec["ppo"]["clip_range"], json!(0.2));
    assert!(rec["ppo"].get("seed").is_none() && rec["ppo"].get("objectives").is_none());
    // The record is a run file for the same run.
    let again = Settings::resolve(&rec).unwrap();
    assert_eq!(again.record(None), s.record(None));
    // Reward weights and the recurrent learner's own knobs.
    let s = Settings::resolve(&json!({
        "agent": "lstm", "reward": { "err": 0.25 }, "lstm_hidden": 32, "ppo": { "n_steps": 64 },
        "bf16_recurrent": false
    }))
    .unwrap();
    assert_eq!(s.reward.err, 0.25);
    match &s.algo {
        Algo::Lstm(r) => assert_eq!(
            (
                r.lstm_hidden,
                r.ppo.n_steps,
                r.ppo.batch_size,
                r.bf16_recurrent
            ),
            (32, 64, 128, false)
        ),
        _ => panic!("lstm trains the recurrent learner"),
    }
    assert_eq!(s.record(None)["bf16_recurrent"], json!(false));
    let c = s.train_config(PathBuf::from("x"), Path::new("x"));
    assert_eq!((c.card.lstm_hidden, c.card.reward.err), (Some(32), 0.25));
}

#[test]
fn mistakes_get_one_line_that_says_what_to_do() {
    for (v, needle) in [
        (json!({}), "no agent"),
        (json!({ "agent": "ppo" }), "unknown agent"),
        (
            json!({ "agent": "dist", "lamda": 3 }),
            "unknown setting `lamda`",
        ),
        (
            json!({ "agent": "dist", "ppo": { "learnin_rate": 1 } }),
            "unknown setting `ppo.learnin_rate`",
        ),
        (
            json!({ "agent": "dist", "ppo": { "seed": 1 } }),
            "`seed` at the top level",
        ),
        (
            json!({ "agent": "dist", "ppo": { "n_envs": 1 } }),
            "`envs` at the top level",
        ),
        (
            json!({ "agent": "dist", "ppo": { "batch_size": 0 } }),
            "must be positive",
        ),
        (json!({ "agent": "dist", "ppo": { "gamma": 1.5 } }), "gamma"),
        (
            json!({ "agent": "dist", "ppo": { "learning_rate": "fast" } }),
            "ppo:",
        ),
        (
            json!({ "agent": "dist", "reward": { "error": 1 } }),
            "reward has action, err, nav",
        ),
        (
            json!({ "agent": "dist", "envs": 0 }),
            "`envs` must be positive",
        ),
        (
            json!({ "agent": "dist", "lambda": 3 }),
            "--lambda weighs the SER utility",
        ),
        (json!({ "agent": "dist", "wind": "breezy" }), "wind:"),
        (json!({ "agent": "dist", "wind": { "Gale": 1 } }), "wind:"),
        (
            json!({ "agent": "dist", "lstm_hidden": 8 }),
            "recurrent agent",
        ),
        (
            json!({ "agent": "dist", "bf16_recurrent": true }),
            "recurrent agent",
        ),
        (
            json!({ "agent": "dist", "ideal_model": "d" }),
            "dist-err-learned",
        ),
        (
            json!({ "agent": "dist", "task": { "lambda": 1 } }),
            "--profile flight",
        ),
        (
            json!({ "agent": "ser", "profile": "flight", "wind": "calm" }),
            "draws each episode's wind",
        ),
        (
            json!({ "agent": "ser", "profile": "flight", "task": { "lamda": 1 } }),
            "unknown setting `task.lamda`",
        ),
        (
            json!({ "agent": "dist", "profile": "flight" }),
            "--agent ser",
        ),
    ] {
        let e = Settings::resolve(&v).unwrap_err();
        assert!(e.contains(needle), "{v}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}

#[test]
fn files_flags_and_cards_merge_in_order_with_paths_anchored_where_they_were_written() {
    let toml = parse(
        "agent = \"dist-err-learned\"\nsteps = 2048\nideal_model = \"dyn\"\nwind = { Constant = [0.1, 0, 0] }\n[ppo]\nn_epochs = 3",
        true,
    )
    .unwrap();
    let mut v = toml;
    rebase(&mut v, Path::new("/work/cfg"));
    assert_eq!(v["ideal_model"], "/work/cfg/dyn");
    set(&mut v, "ppo.learning_rate=1e-4", Path::new("")).unwrap();
    set(&mut v, "seed = 4", Path::new("")).unwrap();
    set(&mut v, "wind=calm", Path::new("")).unwrap();
    set(&mut v, "ideal_model=here/dyn", Path::new("/home/me")).unwrap();
    assert!(set(&mut v, "ppo..x=1", Path::new(""))
        .unwrap_err()
        .contains("not a setting name"));
    assert!(set(&mut v, "steps", Path::new(""))
        .unwrap_err()
        .contains("KEY=VALUE"));
    let s = Settings::resolve(&v).unwrap();
    assert_eq!(
        (s.steps, s.seed, s.wind.clone()),
        (2048, 4, Some(Wind::Calm))
    );
    assert_eq!((ppo(&s).n_epochs, ppo(&s).learning_rate), (3, 1e-4));
    assert_eq!(
        s.ideal_dir(Path::new("m/x")),
        Some(PathBuf::from("/home/me/here/dyn"))
    );
    // By default the dynamics beside the model directory, recorded relative to it.
    let d = Settings::resolve(&json!({ "agent": "dist-err-learned" })).unwrap();
    assert_eq!(
        d.ideal_dir(Path::new("/r/models/a")),
        Some(PathBuf::from("/r/models/a/../dynamics"))
    );
    let c = d.train_config(
        PathBuf::from("/r/models/a.partial"),
        Path::new("/r/models/a"),
    );
    assert_eq!(c.card.ideal_model.as_deref(), Some("../dynamics"));
    assert_eq!(
        c.card.training.as_ref().unwrap()["ideal_model"],
        "../dynamics"
    );
    // A card is the run file of the run it records; an old card says it has none.
    let mut card = c.card.clone();
    card.git_commit = "t".into();
    let back = parse(&card.to_json(), false).unwrap();
    assert_eq!(back, *c.card.training.as_ref().unwrap());
    // A card from before cards kept their settings stands for its run on the agent's defaults,
    // as the training scripts ran it; one that the defaults no longer give is refused.
    card.training = None;
    card.steps = 1024;
    card.n_envs = 8;
    let old = parse(&card.to_json(), false).unwrap();
    assert_eq!(old["agent"], "dist-err-learned");
    assert_eq!(
        (old["seed"].as_u64(), old["envs"].as_u64()),
        (Some(0), Some(8))
    );
    card.hidden = vec![32];
    let e = parse(&card.to_json(), false).unwrap_err();
    assert!(e.contains("predates") && e.contains("network"), "{e}");
    card.hidden = vec![64, 64];
    card.profile = Profile::Flight;
    let e = parse(&card.to_json(), false).unwrap_err();
    assert!(e.contains("annealed the learning rate"), "{e}");
    // A calm wind as a card records it reads back.
    assert_eq!(parse_wind(&json!("Calm")).unwrap(), Wind::Calm);
    assert!(parse("[1]", false)
        .unwrap_err()
        .contains("table of settings"));
    assert!(parse("agent = ", true)
        .unwrap_err()
        .contains("not a TOML run file"));
}

#[test]
fn relative_paths_between_directories() {
    assert_eq!(
        relative_to(Path::new("/a/models/dynamics"), Path::new("/a/models/x")),
        PathBuf::from("../dynamics")
    );
    assert_eq!(
        relative_to(Path::new("/a/b/../dyn"), Path::new("/a/runs/s/x")),
        PathBuf::from("../../../dyn")
    );
    assert_eq!(
        relative_to(Path::new("/opt/dyn"), Path::new("/work/x")),
        PathBuf::from("/opt/dyn")
    );
}

/// Every card under models/ is a run file that trains its model again (`policy train --config
/// CARD`), or is refused in one line that says why (the e2e tests retrain some to their first
/// rollouts).
#[test]
fn every_shipped_card_is_its_run_or_says_in_one_line_why_not() {
    fn cards(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() && !p.to_string_lossy().ends_with(".partial") {
                cards(&p, out);
            } else if p.file_name().is_some_and(|n| n == "card.json") {
                out.push(p);
            }
        }
    }
    let mut all = Vec::new();
    cards(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../models"),
        &mut all,
    );
    assert!(all.len() > 20, "{} cards", all.len());
    let mut runs = 0;
    for c in &all {
        let card: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(c).unwrap()).unwrap();
        match read_file(c).and_then(|v| Settings::resolve(&v)) {
            Ok(s) => {
                assert_eq!(s.agent().name(), card["agent"], "{}", c.display());
                assert_eq!(Some(s.seed), card["seed"].as_u64(), "{}", c.display());
                runs += 1;
            }
            Err(e) => {
                assert!(!e.contains('\n'), "{}: {e}", c.display());
                let flight = card["profile"] == "flight" && card.get("training").is_none();
                let dynamics = card["kind"] == "ideal-dynamics";
                assert!(flight || dynamics, "{}: {e}", c.display());
            }
        }
    }
    // All but the dynamics model and the flight profile's old cards (models/default among them).
    assert!(runs >= 50, "{runs} of {} cards are runs", all.len());
}
