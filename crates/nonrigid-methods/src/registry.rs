//! The runs of SHREC'15 Table 1 by their exact names, with the paper's figures (NN, FT, ST, E,
//! DCG on the paper's own 1,200-mesh database), plus our baselines; and the list of implemented
//! families.

use crate::Family;

/// One run as the paper (or our baselines) names it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunInfo {
    /// The Table 1 run name, e.g. `SV-LSF_kpca50`.
    pub name: &'static str,
    /// The participant (group) as Table 1 lists it, or `baseline`.
    pub participant: &'static str,
    /// The paper section describing the method.
    pub section: &'static str,
    /// One line on the method.
    pub method: &'static str,
    /// The paper's NN, FT, ST, E, DCG, where the paper reports them.
    pub paper: Option<[f64; 5]>,
}

// Table 1 figures, verbatim; some happen to resemble constants such as pi/4.
#[allow(clippy::approx_constant)]
const PAPER_RUNS: [RunInfo; 37] = [
    RunInfo {
        name: "SNU_1",
        participant: "Choi",
        section: "5.1",
        method: "SNU: geodesic distance distribution",
        paper: Some([0.8983, 0.5638, 0.6690, 0.5167, 0.8326]),
    },
    RunInfo {
        name: "SNU_2",
        participant: "Choi",
        section: "5.1",
        method: "SNU: geodesic distance distribution",
        paper: Some([0.8992, 0.5657, 0.6706, 0.5181, 0.8335]),
    },
    RunInfo {
        name: "CompactBoFHKS-4D",
        participant: "ElNaghy",
        section: "5.2",
        method: "CompactBoFHKS: compact bag of features of heat kernel signatures",
        paper: Some([0.9817, 0.8722, 0.9080, 0.7476, 0.9581]),
    },
    RunInfo {
        name: "CompactBoFHKS-5D",
        participant: "ElNaghy",
        section: "5.2",
        method: "CompactBoFHKS: compact bag of features of heat kernel signatures",
        paper: Some([0.9775, 0.8582, 0.8988, 0.7356, 0.9533]),
    },
    RunInfo {
        name: "CompactBoFHKS-10D",
        participant: "ElNaghy",
        section: "5.2",
        method: "CompactBoFHKS: compact bag of features of heat kernel signatures",
        paper: Some([0.9842, 0.8714, 0.9082, 0.7465, 0.9582]),
    },
    RunInfo {
        name: "CompactBoFHKS-19D",
        participant: "ElNaghy",
        section: "5.2",
        method: "CompactBoFHKS: compact bag of features of heat kernel signatures",
        paper: Some([0.9825, 0.8672, 0.9059, 0.7440, 0.9575]),
    },
    RunInfo {
        name: "SV-LSF",
        participant: "Furuya",
        section: "5.3",
        method: "SV-LSF: local statistical features with soft super-vector coding",
        paper: Some([1.0000, 0.9797, 0.9974, 0.8292, 0.9977]),
    },
    RunInfo {
        name: "SV-LSF_kpca50",
        participant: "Furuya",
        section: "5.3",
        method: "SV-LSF: local statistical features with soft super-vector coding",
        paper: Some([1.0000, 0.9972, 0.9997, 0.8357, 0.9997]),
    },
    RunInfo {
        name: "HAPT_run1",
        participant: "Giachetti",
        section: "5.4",
        method: "HAPT: histograms of area projection transform",
        paper: Some([0.9983, 0.9657, 0.9821, 0.8150, 0.9919]),
    },
    RunInfo {
        name: "HAPT_run2",
        participant: "Giachetti",
        section: "5.4",
        method: "HAPT: histograms of area projection transform",
        paper: Some([0.9975, 0.9658, 0.9818, 0.8150, 0.9918]),
    },
    RunInfo {
        name: "HAPT_run3",
        participant: "Giachetti",
        section: "5.4",
        method: "HAPT: histograms of area projection transform",
        paper: Some([1.0000, 0.9613, 0.9795, 0.8117, 0.9915]),
    },
    RunInfo {
        name: "SPH_SparseCoding_256",
        participant: "Guler",
        section: "5.5",
        method: "SPH: screened Poisson hyperfields with VLAD / sparse coding",
        paper: Some([0.9967, 0.9510, 0.9662, 0.8008, 0.9868]),
    },
    RunInfo {
        name: "SPH_SparseCoding_1024",
        participant: "Guler",
        section: "5.5",
        method: "SPH: screened Poisson hyperfields with VLAD / sparse coding",
        paper: Some([0.9975, 0.9568, 0.9696, 0.8047, 0.9885]),
    },
    RunInfo {
        name: "SPH_SPEM_VLAD_32",
        participant: "Guler",
        section: "5.5",
        method: "SPH: screened Poisson hyperfields with VLAD / sparse coding",
        paper: Some([0.9942, 0.9106, 0.9460, 0.7778, 0.9757]),
    },
    RunInfo {
        name: "SPH_SPEM_VLAD_64",
        participant: "Guler",
        section: "5.5",
        method: "SPH: screened Poisson hyperfields with VLAD / sparse coding",
        paper: Some([0.9958, 0.9343, 0.9570, 0.7911, 0.9811]),
    },
    RunInfo {
        name: "HKS",
        participant: "Lai",
        section: "5.6",
        method: "global HKS, SA and WKS descriptors and their fusion",
        paper: Some([0.0650, 0.0637, 0.1245, 0.0745, 0.3911]),
    },
    RunInfo {
        name: "SA",
        participant: "Lai",
        section: "5.6",
        method: "global HKS, SA and WKS descriptors and their fusion",
        paper: Some([0.0650, 0.0677, 0.1282, 0.0788, 0.3936]),
    },
    RunInfo {
        name: "WKS",
        participant: "Lai",
        section: "5.6",
        method: "global HKS, SA and WKS descriptors and their fusion",
        paper: Some([0.1342, 0.0744, 0.1374, 0.0833, 0.4089]),
    },
    RunInfo {
        name: "Multi-Feature",
        participant: "Lai",
        section: "5.6",
        method: "global HKS, SA and WKS descriptors and their fusion",
        paper: Some([0.4508, 0.1864, 0.2625, 0.1846, 0.5259]),
    },
    RunInfo {
        name: "SG_L1",
        participant: "Li",
        section: "5.7",
        method: "SG: spectral graph wavelets with intrinsic spatial pyramid matching",
        paper: Some([0.9725, 0.7596, 0.8143, 0.6597, 0.9192]),
    },
    RunInfo {
        name: "SG_L2",
        participant: "Li",
        section: "5.7",
        method: "SG: spectral graph wavelets with intrinsic spatial pyramid matching",
        paper: Some([0.9683, 0.7400, 0.7945, 0.6428, 0.9104]),
    },
    RunInfo {
        name: "SG_L3",
        participant: "Li",
        section: "5.7",
        method: "SG: spectral graph wavelets with intrinsic spatial pyramid matching",
        paper: Some([0.9550, 0.7067, 0.7661, 0.6167, 0.8949]),
    },
    RunInfo {
        name: "SG_L4",
        participant: "Li",
        section: "5.7",
        method: "SG: spectral graph wavelets with intrinsic spatial pyramid matching",
        paper: Some([0.9475, 0.6910, 0.7561, 0.6065, 0.8859]),
    },
    RunInfo {
        name: "SG_L5",
        participant: "Li",
        section: "5.7",
        method: "SG: spectral graph wavelets with intrinsic spatial pyramid matching",
        paper: Some([0.9367, 0.6681, 0.7364, 0.5879, 0.8750]),
    },
    RunInfo {
        name: "FVF-HKS",
        participant: "Limberger",
        section: "5.8",
        method: "FVF: Fisher vectors of spectral signatures",
        paper: Some([0.9608, 0.7254, 0.8093, 0.6446, 0.9136]),
    },
    RunInfo {
        name: "FVF-SIHKS",
        participant: "Limberger",
        section: "5.8",
        method: "FVF: Fisher vectors of spectral signatures",
        paper: Some([0.9800, 0.8249, 0.8826, 0.7178, 0.9503]),
    },
    RunInfo {
        name: "FVF-WKS",
        participant: "Limberger",
        section: "5.8",
        method: "FVF: Fisher vectors of spectral signatures",
        paper: Some([0.9767, 0.8225, 0.8945, 0.7242, 0.9518]),
    },
    RunInfo {
        name: "TSASR256",
        participant: "Nakanishi",
        section: "5.9",
        method: "TSASR: time-series of vertex signatures with scattering",
        paper: Some([0.8133, 0.4638, 0.5445, 0.4203, 0.7498]),
    },
    RunInfo {
        name: "TSASR512",
        participant: "Nakanishi",
        section: "5.9",
        method: "TSASR: time-series of vertex signatures with scattering",
        paper: Some([0.8608, 0.4758, 0.5498, 0.4292, 0.7673]),
    },
    RunInfo {
        name: "TSASR1024",
        participant: "Nakanishi",
        section: "5.9",
        method: "TSASR: time-series of vertex signatures with scattering",
        paper: Some([0.8958, 0.5316, 0.5960, 0.4722, 0.7975]),
    },
    RunInfo {
        name: "SID-1",
        participant: "Pevzner",
        section: "5.10",
        method: "SID: sphere intersection descriptor",
        paper: Some([0.7958, 0.4841, 0.6141, 0.4596, 0.7781]),
    },
    RunInfo {
        name: "SID-2",
        participant: "Pevzner",
        section: "5.10",
        method: "SID: sphere intersection descriptor",
        paper: Some([0.9725, 0.6811, 0.7853, 0.6157, 0.9031]),
    },
    RunInfo {
        name: "SID-3",
        participant: "Pevzner",
        section: "5.10",
        method: "SID: sphere intersection descriptor",
        paper: Some([0.9683, 0.6796, 0.7838, 0.6142, 0.9039]),
    },
    RunInfo {
        name: "SID-4",
        participant: "Pevzner",
        section: "5.10",
        method: "SID: sphere intersection descriptor",
        paper: Some([0.9767, 0.7188, 0.8213, 0.6482, 0.9200]),
    },
    RunInfo {
        name: "SID-5",
        participant: "Pevzner",
        section: "5.10",
        method: "SID: sphere intersection descriptor",
        paper: Some([0.9767, 0.7109, 0.8164, 0.6422, 0.9171]),
    },
    RunInfo {
        name: "EDBCF_AV",
        participant: "Pickup",
        section: "5.11",
        method: "EDBCF: Euclidean distance based canonical forms",
        paper: Some([0.9750, 0.7699, 0.8680, 0.6899, 0.9358]),
    },
    RunInfo {
        name: "EDBCF_NW",
        participant: "Pickup",
        section: "5.11",
        method: "EDBCF: Euclidean distance based canonical forms",
        paper: Some([0.9775, 0.7931, 0.8839, 0.7076, 0.9431]),
    },
];

const BASELINES: [RunInfo; 2] = [
    RunInfo {
        name: "ShapeDNA",
        participant: "baseline",
        section: "Reuter et al. 2006",
        method: "first 100 nonzero Laplace-Beltrami eigenvalues times area, L2",
        paper: None,
    },
    RunInfo {
        name: "D2",
        participant: "baseline",
        section: "Osada et al. 2002",
        method: "D2 shape distribution (rigid), L1",
        paper: None,
    },
];

/// The 37 runs of Table 1, in the paper's order.
pub fn paper_runs() -> &'static [RunInfo] {
    &PAPER_RUNS
}

/// Our baselines (not in the paper).
pub fn baselines() -> &'static [RunInfo] {
    &BASELINES
}

/// Every run: the paper's, then the baselines.
pub fn all_runs() -> Vec<RunInfo> {
    PAPER_RUNS.iter().chain(BASELINES.iter()).copied().collect()
}

/// Looks a run up by its exact name.
pub fn find(name: &str) -> Option<RunInfo> {
    all_runs().into_iter().find(|r| r.name == name)
}

/// Every implemented family of runs.
pub fn families() -> Vec<Box<dyn Family>> {
    [
        crate::snu::family(),
        crate::baselines::shape_dna_family(),
        crate::baselines::d2_family(),
        crate::compact_bof_hks::family(),
        crate::edbcf::family(),
        crate::fvf::family(),
        crate::hapt::family(),
        crate::lai::family(),
        crate::sg::family(),
        crate::sph::family(),
        crate::sid::family(),
        crate::sv_lsf::family(),
        crate::tsasr::family(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The family that computes run `name`, if implemented.
pub fn family_of(name: &str) -> Option<Box<dyn Family>> {
    families().into_iter().find(|f| f.runs().contains(&name))
}

/// True when run `name` is implemented.
pub fn is_implemented(name: &str) -> bool {
    family_of(name).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirty_seven_unique_paper_runs_in_eleven_groups() {
        let runs = paper_runs();
        let mut names: Vec<_> = runs.iter().map(|r| r.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 37);
        let mut groups: Vec<_> = runs.iter().map(|r| r.participant).collect();
        groups.dedup();
        assert_eq!(groups.len(), 11);
    }

    #[test]
    fn every_family_run_is_registered() {
        for f in families() {
            for r in f.runs() {
                assert!(
                    find(r).is_some(),
                    "family {} makes unregistered run {r}",
                    f.id()
                );
            }
        }
    }
}
