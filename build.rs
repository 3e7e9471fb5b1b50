//! SUNDIALS' OpenMP vectors (sundials-sys feature `nvecopenmp`) call into GCC's OpenMP
//! runtime, which sundials-sys does not link itself.
fn main() {
    println!("cargo:rustc-link-lib=gomp");
}
