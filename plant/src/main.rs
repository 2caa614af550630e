//! `nncomp-plant`: the plant process. Its transport and loop arrive with the
//! two-process issue; until then it only says so.

fn main() {
    eprintln!("nncomp-plant: the two-process plant is not built yet; use `nncomp sim`");
    std::process::exit(2);
}
