//! `asmc visibility`: the renderer's pre-screen. One JSON frame per line
//! in, one line of visible pixel counts out, until standard input ends.

use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use asmc::preview::pixel_counts::{count_pixels, FrameRequest, MeshCache};
use clap::Args;
use serde_json::json;
use std::io::{BufRead, Read, Write};

/// A request line may hold the inline meshes of a few hands and the poses
/// of thousands of parts, never more than this.
const MAX_LINE: u64 = 64 << 20;

#[derive(Args)]
#[command(after_help = "\
Each input line is one frame:
  {\"width\": 512, \"height\": 512, \"K\": [[fx,0,cx],[0,fy,cy],[0,0,1]],
   \"world_from_cam\": 4x4 (OpenCV axes: x right, y down, z forward),
   \"objects\": [{\"id\": 1, \"mesh\": \"/abs/meshes/board.stl\", \"pose\": 4x4},
               {\"id\": 9, \"vertices\": [[x,y,z],...], \"triangles\": [[i,j,k],...]}]}
K has pixel edges at integers (the centre of a 512 x 512 image is 256, 256), as in render jobs;
meshes are in metres and read once; a pose left out is the identity.
Each output line is {\"pixels\": {\"1\": 1234, \"9\": 0}} with every id asked, or
{\"error\": \"line N: ...\"} for a request that cannot be counted (the next line is read as usual).")]
pub struct VisibilityArgs {}

pub fn run(_args: VisibilityArgs) -> u8 {
    let stdin = std::io::stdin();
    let mut input = stdin.lock();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut cache = MeshCache::default();
    let mut line = Vec::new();
    for number in 1u64.. {
        line.clear();
        match (&mut input).take(MAX_LINE + 1).read_until(b'\n', &mut line) {
            Ok(0) => return EXIT_OK,
            Ok(_) => {}
            Err(e) => {
                eprintln!("error: cannot read standard input: {e}");
                return EXIT_USAGE;
            }
        }
        if line.len() as u64 > MAX_LINE {
            eprintln!("error: line {number} is longer than {MAX_LINE} bytes");
            return EXIT_USAGE;
        }
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let answer = serde_json::from_slice::<FrameRequest>(&line)
            .map_err(|e| e.to_string())
            .and_then(|req| count_pixels(&req, &mut cache).map_err(|e| e.to_string()));
        let reply = match answer {
            Ok(counts) => {
                let pixels: serde_json::Map<String, serde_json::Value> = counts
                    .into_iter()
                    .map(|(id, n)| (id.to_string(), n.into()))
                    .collect();
                json!({ "pixels": pixels })
            }
            Err(message) => json!({ "error": format!("line {number}: {message}") }),
        };
        // The renderer waits for each answer before it sends the next frame.
        if writeln!(out, "{reply}").and_then(|()| out.flush()).is_err() {
            return EXIT_OK;
        }
    }
    EXIT_OK
}
