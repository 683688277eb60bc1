//! What the vector operations of the batch kernel cost on this processor:
//! throughput of 256-bit loads, broadcasts and stores, and the latency of a
//! 256-bit store read back (a spill), the throughput of a store beside one or
//! two loads, the latency of multiply-add, multiply and add, and that of the
//! scalar operations on a single run's chain (multiply-add, division, square
//! root, truncation, maximum, blend, a scalar store read back), each
//! from a loop of hand-written AVX instructions (x86-64 with AVX and FMA only).
//! `cargo run --release -p geardyn --example machine_costs`. Last, how far
//! ahead of a waiting chain the core finds independent work: ten dependent
//! multiply-adds (50 cycles) with 120 independent 256-bit operations placed
//! after the chain in program order or spread between its links.
//!
//! Times are in ns and in cycles, the cycle taken as the measured latency of
//! `vaddpd` divided by its latency in cycles: 3 unless given as the first
//! argument (`-- 4` where an add takes four cycles). On this project's
//! first development machine (Zen 1) the multiply-add and the multiply then come out
//! at 5.0 and 4.0 cycles, on the Zen 3 of the eighth session at 4.0 and 3.0.
//! docs/benchmarks.md quotes its output.

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::asm;
    use std::arch::x86_64::{_mm256_set1_pd, _mm256_setzero_pd};
    use std::time::Instant;

    /// Repetitions of each loop body; every body holds 16 units (instructions,
    /// or the store and load of `spill`).
    const N: u64 = 20_000_000;

    /// Seconds per unit of `body`, run N times over a 64-byte aligned buffer.
    fn per_instruction(body: unsafe fn(*mut f64, u64)) -> f64 {
        #[repr(align(64))]
        struct Buf([f64; 64]);
        let mut buf = Buf([1.0; 64]);
        let t = Instant::now();
        // SAFETY: the bodies read and write within the first 256 bytes of
        // `buf` and need AVX and FMA, checked by the caller.
        unsafe { body(buf.0.as_mut_ptr(), N) };
        t.elapsed().as_secs_f64() / (N as f64 * 16.0)
    }

    macro_rules! body {
        ($name:ident, $ins:literal) => {
            body!($name, $ins, 1.0);
        };
        ($name:ident, $ins:literal, $start:literal) => {
            #[target_feature(enable = "avx,fma")]
            unsafe fn $name(p: *mut f64, n: u64) {
                // ymm0 the chain (1.0 unless told, so that no value becomes
                // subnormal), ymm1 = 1.0 and ymm2 = 0.0 its other operands.
                let mut x = _mm256_set1_pd($start);
                let (one, zero) = (_mm256_set1_pd(1.0), _mm256_setzero_pd());
                for _ in 0..n {
                    asm!(
                        $ins, $ins, $ins, $ins, $ins, $ins, $ins, $ins,
                        $ins, $ins, $ins, $ins, $ins, $ins, $ins, $ins,
                        "/* {p} */",
                        p = in(reg) p,
                        inout("ymm0") x,
                        in("ymm1") one,
                        in("ymm2") zero,
                        options(nostack),
                    );
                }
                std::hint::black_box(x);
            }
        };
    }

    body!(ymm_loads, "vmovapd ymm0, [{p}]");
    body!(broadcasts, "vbroadcastsd ymm0, qword ptr [{p}]");
    body!(ymm_stores, "vmovapd [{p} + 64], ymm1");
    body!(
        spill,
        "vmovapd [{p} + 128], ymm0\nvmovapd ymm0, [{p} + 128]"
    );
    body!(
        store_and_load,
        "vmovapd [{p} + 64], ymm1\nvmovapd ymm0, [{p} + 192]"
    );
    body!(
        store_and_two_loads,
        "vmovapd [{p} + 64], ymm1\nvmovapd ymm0, [{p} + 192]\nvmovapd ymm0, [{p} + 224]"
    );
    body!(fma_latency, "vfmadd231pd ymm0, ymm1, ymm2");
    body!(scalar_fma_latency, "vfmadd231sd xmm0, xmm1, xmm2");
    body!(round_latency, "vroundsd xmm0, xmm0, xmm0, 3");
    body!(max_latency, "vmaxsd xmm0, xmm0, xmm2");
    body!(blend_latency, "vblendvpd ymm0, ymm0, ymm1, ymm2");
    body!(
        scalar_spill,
        "vmovsd [{p} + 128], xmm0\nvmovsd xmm0, [{p} + 128]"
    );

    // Latencies of the division and the square root, on operands with a full
    // mantissa (1.7, not 1.0): x -> 1 / x keeps x at 1.7 and 1 / 1.7; x ->
    // sqrt(x)^2 at 1.7 (the square's multiplication is subtracted by the caller).
    body!(div_latency, "vdivsd xmm0, xmm1, xmm0", 1.7);
    body!(
        sqrt_square_latency,
        "vsqrtsd xmm0, xmm0, xmm0\nvmulsd xmm0, xmm0, xmm0",
        1.7
    );
    body!(mul_latency, "vmulpd ymm0, ymm0, ymm1");
    body!(add_latency, "vaddpd ymm0, ymm0, ymm1");

    // How far ahead of a waiting instruction the core finds work: a chain of
    // ten dependent multiply-adds (ymm0, 50 cycles) and 120 independent
    // 256-bit adds, multiplies and logic operations, either all after the
    // chain in program order or spread between its links (12 after each).
    macro_rules! six {
        () => {
            concat!(
                "vaddpd ymm3, ymm1, ymm2\n",
                "vmulpd ymm4, ymm1, ymm2\n",
                "vandpd ymm5, ymm1, ymm2\n",
                "vaddpd ymm6, ymm1, ymm2\n",
                "vmulpd ymm7, ymm1, ymm2\n",
                "vorpd ymm8, ymm1, ymm2\n"
            )
        };
    }
    macro_rules! link {
        () => {
            "vfmadd231pd ymm0, ymm1, ymm2\n"
        };
    }
    macro_rules! overlap {
        ($name:ident, $($part:expr),+) => {
            #[target_feature(enable = "avx,fma")]
            unsafe fn $name(n: u64) {
                let mut x = _mm256_set1_pd(1.0);
                let (one, zero) = (_mm256_set1_pd(1.0), _mm256_setzero_pd());
                for _ in 0..n {
                    asm!(
                        $($part),+,
                        inout("ymm0") x,
                        in("ymm1") one,
                        in("ymm2") zero,
                        out("ymm3") _, out("ymm4") _, out("ymm5") _,
                        out("ymm6") _, out("ymm7") _, out("ymm8") _,
                        options(nostack, nomem),
                    );
                }
                std::hint::black_box(x);
            }
        };
    }
    // Five links of the chain, thirty independent operations, and two links
    // with twelve independent operations after each.
    macro_rules! links5 {
        () => {
            concat!(link!(), link!(), link!(), link!(), link!())
        };
    }
    macro_rules! thirty {
        () => {
            concat!(six!(), six!(), six!(), six!(), six!())
        };
    }
    macro_rules! spread2 {
        () => {
            concat!(link!(), six!(), six!(), link!(), six!(), six!())
        };
    }
    overlap!(
        chain_then_independent,
        links5!(),
        links5!(),
        thirty!(),
        thirty!(),
        thirty!(),
        thirty!()
    );
    overlap!(independent_only, thirty!(), thirty!(), thirty!(), thirty!());
    overlap!(chain_only, links5!(), links5!());
    overlap!(
        chain_spread,
        spread2!(),
        spread2!(),
        spread2!(),
        spread2!(),
        spread2!()
    );

    /// Seconds per run of an `overlap!` body.
    fn per_body(body: unsafe fn(u64)) -> f64 {
        let n = 2_000_000;
        let t = Instant::now();
        // SAFETY: register-only AVX and FMA instructions, checked by the caller.
        unsafe { body(n) };
        t.elapsed().as_secs_f64() / n as f64
    }

    pub fn main() {
        if !(is_x86_feature_detected!("avx") && is_x86_feature_detected!("fma")) {
            println!("this processor has no AVX and FMA: nothing to measure");
            return;
        }
        let add_cycles: f64 = std::env::args()
            .nth(1)
            .and_then(|a| a.parse().ok())
            .unwrap_or(3.0);
        let add = per_instruction(add_latency);
        let cycle = add / add_cycles;
        let mul = per_instruction(mul_latency);
        let rows: [(&str, f64); 16] = [
            ("256-bit load (throughput)", per_instruction(ymm_loads)),
            (
                "broadcast of one f64 (throughput)",
                per_instruction(broadcasts),
            ),
            ("256-bit store (throughput)", per_instruction(ymm_stores)),
            // (Its body's unit is a store and the load of what it stored.)
            ("256-bit store read back (latency)", per_instruction(spill)),
            // (Units of a store beside one or two loads of other addresses.)
            (
                "256-bit store and load (throughput)",
                per_instruction(store_and_load),
            ),
            (
                "256-bit store and two loads (throughput)",
                per_instruction(store_and_two_loads),
            ),
            ("vfmadd231pd (latency)", per_instruction(fma_latency)),
            ("vmulpd (latency)", mul),
            ("vaddpd (latency, the cycle's measure)", add),
            ("vfmadd231sd (latency)", per_instruction(scalar_fma_latency)),
            ("vdivsd (latency)", per_instruction(div_latency)),
            (
                "vsqrtsd (latency)",
                per_instruction(sqrt_square_latency) - mul,
            ),
            ("vroundsd (latency)", per_instruction(round_latency)),
            ("vmaxsd (latency)", per_instruction(max_latency)),
            ("vblendvpd (latency)", per_instruction(blend_latency)),
            // (Its body's unit is a store and the load of what it stored.)
            (
                "scalar store read back (latency)",
                per_instruction(scalar_spill),
            ),
        ];
        println!("{:40} {:>8} {:>8}", "operation", "ns", "cycles");
        for (name, t) in rows {
            println!("{name:40} {:8.3} {:8.2}", t * 1e9, t / cycle);
        }
        println!(
            "(cycle = vaddpd latency / {add_cycles} = {:.3} ns)",
            cycle * 1e9
        );
        println!(
            "\n{:62} {:>8}",
            "10 dependent multiply-adds and 120 independent ops", "cycles"
        );
        for (name, body) in [
            ("the chain alone", chain_only as unsafe fn(u64)),
            ("the independent ops alone", independent_only),
            (
                "the independent ops after the chain",
                chain_then_independent,
            ),
            ("the independent ops spread between its links", chain_spread),
        ] {
            println!("{name:62} {:8.1}", per_body(body) / cycle);
        }
    }
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    x86::main();
    #[cfg(not(target_arch = "x86_64"))]
    println!("the measurements are written for x86-64");
}
