//! `bench design`: the gain design and the paper's bounds.

use common::cli::ParamArgs;
use common::design::Design;
use common::report::Document;
use serde::{Deserialize, Serialize};

use crate::Failure;

#[derive(clap::Args)]
pub struct DesignArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Hurwitz coefficients b2,b3,b4 of s³ + b2 s² + b3 s + b4.
    #[arg(long, value_name = "B2,B3,B4", value_parser = parse_b, allow_hyphen_values = true)]
    pub b: Option<[f64; 3]>,
    /// σ of Γ = -A_c b - σ b.
    #[arg(long, allow_hyphen_values = true)]
    pub sigma: Option<f64>,
    /// θ of (s + θ)^(n-1).
    #[arg(long, allow_hyphen_values = true)]
    pub theta: Option<f64>,
    /// θ1, the first switching gain.
    #[arg(long, allow_hyphen_values = true)]
    pub theta1: Option<f64>,
    /// Uncertainty bound α of (16).
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<f64>,
    /// Uncertainty bound ε of (17).
    #[arg(long, allow_hyphen_values = true)]
    pub epsilon: Option<f64>,
    /// Uncertainty bound φ of (17) (not the controller's φ).
    #[arg(long, allow_hyphen_values = true)]
    pub phi_bound: Option<f64>,
    /// Margin μ > 0 of (37).
    #[arg(long, allow_hyphen_values = true)]
    pub mu: Option<f64>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn parse_b(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("'{p}': {e}")))
        .collect::<Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|v| format!("expected three numbers b2,b3,b4, got {}", v.len()))
}

/// `bench design --json`: the design, versioned.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignJson {
    pub schema_version: u32,
    #[serde(flatten)]
    pub design: Design,
}

// 2: `design.bounds.Err` is the two numbers (theta, needed), not a sentence.
common::report::document!(DesignJson, "bench design --json", 2);

pub fn run(args: &DesignArgs) -> Result<(), Failure> {
    let d = scenario(args)?.design()?;
    if args.json {
        let doc = DesignJson {
            schema_version: DesignJson::SCHEMA_VERSION,
            design: d,
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(|source| Failure::Json {
                what: "the design",
                source,
            })?
        );
    } else {
        print(&d);
    }
    Ok(())
}

/// The scenario with the design flags applied, checked.
fn scenario(args: &DesignArgs) -> Result<common::config::Config, Failure> {
    let mut cfg = args.params.resolve()?;
    if let Some(b) = &args.b {
        cfg.observer.b = [1.0, b[0], b[1], b[2]];
    }
    for (slot, flag) in [
        (&mut cfg.observer.sigma, args.sigma),
        (&mut cfg.observer.theta, args.theta),
        (&mut cfg.observer.theta1, args.theta1),
        (&mut cfg.bounds.alpha, args.alpha),
        (&mut cfg.bounds.epsilon, args.epsilon),
        (&mut cfg.bounds.phi, args.phi_bound),
        (&mut cfg.bounds.mu, args.mu),
    ] {
        if let Some(v) = flag {
            *slot = v;
        }
    }
    cfg.validate()?;
    Ok(cfg)
}

fn print(d: &Design) {
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let poles = |v: &[common::design::Pole]| {
        v.iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("Observer linear gain (eq. 20, 22)");
    println!("  b = [{}], σ = {}", list(&d.b), d.sigma);
    println!("  Γ = -A_c b - σ b = [{}]   (as printed)", list(&d.gamma));
    println!(
        "  l = -Γ           = [{}]   (injected as + l e, e = y - ẑ1)",
        list(&d.l)
    );
    println!("  poles of A_c - l cᵀ: {}", poles(&d.observer_poles));
    println!("Observer switching gains (eq. 29)");
    println!(
        "  θ = {}, θ1 = {}: Θ = [{}]",
        d.theta,
        d.theta1,
        list(&d.switching_gains)
    );
    println!(
        "  poles of the sliding dynamics θ D: {}",
        poles(&d.sliding_poles)
    );
    println!("Lyapunov (eq. 32-34): P D + Dᵀ P = -I");
    for row in &d.p {
        println!(
            "  [{}]",
            row.iter()
                .map(|x| format!("{x:>9.5}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    println!(
        "  λmax(P) = {:.5}, λmin(P) = {:.5}, ‖P_n‖ = {:.5}",
        d.lambda_max_p, d.lambda_min_p, d.pn_norm
    );
    let u = &d.uncertainty;
    println!(
        "Bounds for α = {}, ε = {}, φ = {}, μ = {}, ξ = {}",
        u.alpha, u.epsilon, u.phi, u.mu, d.xi
    );
    match &d.bounds {
        Ok(b) => {
            println!("  δ (41), estimation error of z1, z2:  {:.6e}", b.delta);
            println!("  η (47), least controller gain:       {:.6e}", b.eta_min);
            println!("  (50), tracking bound |y - yr|:      {:.6e}", b.tracking);
        }
        Err(e) => println!("  no bound: {e}"),
    }
}
