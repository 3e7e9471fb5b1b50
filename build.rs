//! SUNDIALS' OpenMP vectors (sundials-sys feature `nvecopenmp`) call into GCC's OpenMP
//! runtime, which sundials-sys does not link itself.
fn main() {
    // Without this line cargo reruns the script, and so rebuilds the crate, whenever any file of
    // the package changes: a `pip install` into `.venv/` made the next build compile bondsim again.
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rustc-link-lib=gomp");
}
