//! Euclidean clustering as connected components of occupied voxels (26-neighbourhood): two
//! points share a cluster when a chain of occupied voxels links them.

use std::collections::HashMap;

use super::cloud::PixelCloud;

/// One cluster of the cloud left after cropping and table removal.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    pub centroid: [f32; 3],
    pub min: [f32; 3],
    pub max: [f32; 3],
    /// Indices into the clustered cloud.
    pub members: Vec<u32>,
}

impl Cluster {
    /// Extent along x, y, z (m).
    pub fn size(&self) -> [f32; 3] {
        [0, 1, 2].map(|i| self.max[i] - self.min[i])
    }
}

/// Clustering settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClusterParams {
    /// Voxel edge (m): gaps wider than about one voxel separate objects.
    pub voxel: f32,
    /// Clusters with fewer points are dropped as noise.
    pub min_points: usize,
}

impl Default for ClusterParams {
    fn default() -> Self {
        Self {
            voxel: 0.01,
            min_points: 40,
        }
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

/// Clusters `cloud`; the result is sorted by size (most points first), ties by centroid y.
pub fn cluster_cloud(cloud: &PixelCloud, params: &ClusterParams) -> Vec<Cluster> {
    if cloud.is_empty() || params.voxel.is_nan() || params.voxel <= 0.0 {
        return Vec::new();
    }
    let inv = 1.0 / params.voxel;
    let key = |p: [f32; 3]| {
        [
            (p[0] * inv).floor() as i32,
            (p[1] * inv).floor() as i32,
            (p[2] * inv).floor() as i32,
        ]
    };
    let mut voxels: HashMap<[i32; 3], u32> = HashMap::with_capacity(cloud.len() / 4 + 1);
    let mut point_voxel = Vec::with_capacity(cloud.len());
    for p in &cloud.points {
        let n = voxels.len() as u32;
        let id = *voxels.entry(key(*p)).or_insert(n);
        point_voxel.push(id);
    }
    let mut parent: Vec<u32> = (0..voxels.len() as u32).collect();
    for (k, &id) in &voxels {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if (dx, dy, dz) <= (0, 0, 0) {
                        continue;
                    }
                    if let Some(&o) = voxels.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        let (a, b) = (find(&mut parent, id), find(&mut parent, o));
                        if a != b {
                            parent[a.max(b) as usize] = a.min(b);
                        }
                    }
                }
            }
        }
    }
    let mut root_cluster: HashMap<u32, usize> = HashMap::new();
    let mut members: Vec<Vec<u32>> = Vec::new();
    for (i, &v) in point_voxel.iter().enumerate() {
        let r = find(&mut parent, v);
        let c = *root_cluster.entry(r).or_insert_with(|| {
            members.push(Vec::new());
            members.len() - 1
        });
        members[c].push(i as u32);
    }
    let mut out: Vec<Cluster> = members
        .into_iter()
        .filter(|m| m.len() >= params.min_points.max(1))
        .map(|m| summarise(cloud, m))
        .collect();
    out.sort_by(|a, b| {
        b.members
            .len()
            .cmp(&a.members.len())
            .then(a.centroid[1].total_cmp(&b.centroid[1]))
    });
    out
}

fn summarise(cloud: &PixelCloud, members: Vec<u32>) -> Cluster {
    let mut sum = [0.0f64; 3];
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for &i in &members {
        let p = cloud.points[i as usize];
        for k in 0..3 {
            sum[k] += f64::from(p[k]);
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    let n = members.len().max(1) as f64;
    Cluster {
        centroid: sum.map(|s| (s / n) as f32),
        min,
        max,
        members,
    }
}
