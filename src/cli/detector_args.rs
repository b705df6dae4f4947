//! The detector options `asmc run` and `asmc serve` share, and the value
//! parsers of their flags.

use asmc::runtime::backend::BackendKind;
use asmc::runtime::decode::PostprocessConfig;
use std::path::PathBuf;

pub fn parse_backend(s: &str) -> Result<BackendKind, String> {
    s.parse()
}

pub fn parse_unit(s: &str) -> Result<f32, String> {
    let v: f32 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is outside 0..1"))
    }
}

pub fn parse_agreement(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{v} must lie in (0, 1]"))
    }
}

pub fn parse_positive(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) | Err(_) => Err(format!("`{s}` is not a positive whole number")),
        Ok(v) => Ok(v),
    }
}

pub fn parse_fps(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive frame rate")),
    }
}

/// Options shared by `run` and `serve`: what to load and how to decide.
#[derive(Debug, Clone, clap::Args)]
pub struct DetectorArgs {
    /// The build directory (`asmc build -o DIR`): its `runtime.json` and
    /// state pictures.
    #[arg(long, value_name = "DIR", required_unless_present = "tables")]
    pub build: Option<PathBuf>,
    /// The runtime tables (`runtime.json`) by themselves, instead of --build.
    #[arg(long, value_name = "T", conflicts_with = "build")]
    pub tables: Option<PathBuf>,
    /// The ONNX state detector (YOLOv8/v9 export, optionally state-aware).
    #[arg(long, value_name = "M")]
    pub model: PathBuf,
    /// Inference backend: `tract` (built in) or `onnxruntime` (needs
    /// `pip install onnxruntime==1.31.1` or ORT_DYLIB_PATH).
    #[arg(long, default_value = "tract", value_parser = parse_backend)]
    pub backend: BackendKind,
    /// Minimum class score of a detection.
    #[arg(long, default_value_t = 0.25, value_parser = parse_unit)]
    pub conf: f32,
    /// IoU above which NMS suppresses a box of the same class.
    #[arg(long, default_value_t = 0.45, value_parser = parse_unit)]
    pub iou: f32,
    /// Frames in the confirmation vote (default: the tables' `vote.window`).
    #[arg(long, value_parser = parse_positive)]
    pub window: Option<usize>,
    /// Share of the window a state needs (default: the tables' value).
    #[arg(long, value_parser = parse_agreement)]
    pub min_agreement: Option<f64>,
    /// Refuse a model trained on another build than the tables (a warning
    /// without it), and a model or tables that carry no build id.
    #[arg(long)]
    pub strict: bool,
}

impl DetectorArgs {
    /// `runtime.json`, named by --tables or found in --build.
    pub fn tables_path(&self) -> PathBuf {
        match (&self.tables, &self.build) {
            (Some(t), _) => t.clone(),
            (None, Some(dir)) => dir.join("runtime.json"),
            // clap requires one of the two.
            (None, None) => PathBuf::from("runtime.json"),
        }
    }

    /// The thresholds as the runtime takes them.
    pub fn post(&self) -> PostprocessConfig {
        PostprocessConfig {
            conf_threshold: self.conf,
            iou_threshold: self.iou,
            ..PostprocessConfig::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::run::RunArgs;
    use crate::cli::serve::ServeArgs;
    use clap::Parser;

    #[derive(Debug, Parser)]
    enum Cli {
        Run(RunArgs),
        Serve(ServeArgs),
    }

    #[test]
    fn run_arguments_parse_with_defaults() {
        let cli = Cli::try_parse_from([
            "asmc", "run", "--tables", "t.json", "--model", "m.onnx", "a.png", "dir",
        ])
        .expect("parses");
        let Cli::Run(r) = cli else {
            panic!("run expected")
        };
        assert_eq!(r.frames, vec![PathBuf::from("a.png"), PathBuf::from("dir")]);
        assert_eq!(r.detector.backend, BackendKind::Tract);
        assert_eq!((r.detector.conf, r.detector.iou), (0.25, 0.45));
        assert_eq!(r.detector.window, None);
        assert_eq!(r.fps, None);
        assert_eq!(r.detector.tables_path(), PathBuf::from("t.json"));
        let Cli::Run(r) = Cli::try_parse_from([
            "asmc", "run", "--build", "build/d", "--model", "m.onnx", "a.png",
        ])
        .expect("parses") else {
            panic!("run expected")
        };
        assert_eq!(
            r.detector.tables_path(),
            PathBuf::from("build/d/runtime.json")
        );
        for both_or_none in [
            &["asmc", "run", "--model", "m", "a.png"][..],
            &[
                "asmc", "run", "--build", "b", "--tables", "t", "--model", "m", "a.png",
            ],
        ] {
            assert!(
                Cli::try_parse_from(both_or_none).is_err(),
                "{both_or_none:?}"
            );
        }
    }

    #[test]
    fn bad_values_are_usage_errors() {
        let base = ["asmc", "run", "--tables", "t", "--model", "m", "f.png"];
        for extra in [
            &["--backend", "cuda"][..],
            &["--conf", "1.5"],
            &["--window", "0"],
            &["--min-agreement", "0"],
            &["--fps", "-1"],
        ] {
            let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
            assert!(Cli::try_parse_from(args).is_err(), "{extra:?}");
        }
        assert!(Cli::try_parse_from(["asmc", "run", "--tables", "t", "--model", "m"]).is_err());
    }

    #[test]
    fn serve_listens_on_loopback_by_default() {
        let cli = Cli::try_parse_from([
            "asmc",
            "serve",
            "--tables",
            "t",
            "--model",
            "m",
            "--backend",
            "onnxruntime",
            "--queue",
            "3",
        ])
        .expect("parses");
        let Cli::Serve(s) = cli else {
            panic!("serve expected")
        };
        assert!(s.listen.ip().is_loopback());
        assert_eq!(s.detector.backend, BackendKind::OnnxRuntime);
        assert_eq!(s.queue, 3);
        assert!(!s.allow_remote);
    }
}
