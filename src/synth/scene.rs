//! A procedural street: road, parking, sidewalks, terrain, buildings, fences, hedges, trees
//! (trunk + canopy), poles, traffic signs, parked and moving cars, trucks, cyclists and people,
//! laid along the x axis of the world; each primitive carries its material and instance id.

use crate::core::rng::Rng;

/// What a surface is; it decides the label (KITTI raw id or nuScenes fine id) and the remission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    /// the road surface
    Road,
    /// the parking lane beside the road (+y side)
    Parking,
    /// sidewalk
    Sidewalk,
    /// unpaved ground
    Terrain,
    /// building
    Building,
    /// fence
    Fence,
    /// hedges and tree canopies
    Vegetation,
    /// tree trunk
    Trunk,
    /// pole at the kerb
    Pole,
    /// traffic sign
    TrafficSign,
    /// parked car
    Car,
    /// car driving in either lane
    MovingCar,
    /// truck driving in either lane
    Truck,
    /// cyclist riding at the road edge
    Bicyclist,
    /// pedestrian on the sidewalk
    Person,
}

impl Material {
    /// SemanticKITTI raw semantic id.
    pub fn kitti_id(self) -> u32 {
        match self {
            Material::Road => 40,
            Material::Parking => 44,
            Material::Sidewalk => 48,
            Material::Terrain => 72,
            Material::Building => 50,
            Material::Fence => 51,
            Material::Vegetation => 70,
            Material::Trunk => 71,
            Material::Pole => 80,
            Material::TrafficSign => 81,
            Material::Car => 10,
            Material::MovingCar => 252,
            Material::Truck => 18,
            Material::Bicyclist => 31,
            Material::Person => 30,
        }
    }
    /// nuScenes-lidarseg fine id (category.json index).
    pub fn nuscenes_id(self) -> u32 {
        match self {
            Material::Road | Material::Parking => 24,
            Material::Sidewalk => 26,
            Material::Terrain => 27,
            Material::Building | Material::Pole | Material::TrafficSign => 28,
            Material::Fence => 9,
            Material::Vegetation | Material::Trunk => 30,
            Material::Car | Material::MovingCar => 17,
            Material::Truck => 23,
            Material::Bicyclist => 14,
            Material::Person => 2,
        }
    }
    /// Mean remission in [0, 1].
    pub fn remission(self) -> f32 {
        match self {
            Material::Road | Material::Parking => 0.22,
            Material::Sidewalk => 0.30,
            Material::Terrain => 0.38,
            Material::Building => 0.20,
            Material::Fence => 0.28,
            Material::Vegetation => 0.42,
            Material::Trunk => 0.30,
            Material::Pole => 0.45,
            Material::TrafficSign => 0.92,
            Material::Car | Material::MovingCar | Material::Truck => 0.12,
            Material::Bicyclist | Material::Person => 0.32,
        }
    }
}

/// A primitive solid, in world coordinates (metres, z up from the ground).
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// axis-aligned box
    Box {
        /// the corner of smallest x, y and z
        min: [f32; 3],
        /// the corner of largest x, y and z
        max: [f32; 3],
    },
    /// vertical cylinder
    Cylinder {
        /// the axis's position (x, y)
        c: [f32; 2],
        /// radius
        r: f32,
        /// bottom height
        z0: f32,
        /// top height
        z1: f32,
    },
    /// sphere
    Sphere {
        /// centre (x, y, z)
        c: [f32; 3],
        /// radius
        r: f32,
    },
}

impl Shape {
    /// Bounding circle in the ground plane: centre and radius.
    pub fn footprint(&self) -> ([f32; 2], f32) {
        match *self {
            Shape::Box { min, max } => {
                let c = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0];
                (c, ((max[0] - min[0]).hypot(max[1] - min[1])) / 2.0)
            }
            Shape::Cylinder { c, r, .. } => (c, r),
            Shape::Sphere { c, r } => ([c[0], c[1]], r),
        }
    }
    /// The shape moved by `dx`, `dy` in the ground plane (heights unchanged).
    pub fn shifted(&self, dx: f32, dy: f32) -> Shape {
        match *self {
            Shape::Box { min, max } => Shape::Box {
                min: [min[0] + dx, min[1] + dy, min[2]],
                max: [max[0] + dx, max[1] + dy, max[2]],
            },
            Shape::Cylinder { c, r, z0, z1 } => Shape::Cylinder {
                c: [c[0] + dx, c[1] + dy],
                r,
                z0,
                z1,
            },
            Shape::Sphere { c, r } => Shape::Sphere {
                c: [c[0] + dx, c[1] + dy, c[2]],
                r,
            },
        }
    }
}

/// One primitive of the scene, what it is made of, and how it moves.
#[derive(Clone, Copy, Debug)]
pub struct Object {
    /// the solid at time 0
    pub shape: Shape,
    /// what the surface is
    pub material: Material,
    /// the instance id its thing's primitives share (from 1); 0 for stuff
    pub instance: u16,
    /// speed along +x in m/s (0 for static objects)
    pub speed: f32,
}

/// Ground zones by lateral position (world y, metres).
pub fn ground_material(y: f32) -> Material {
    let a = y.abs();
    if a < 4.5 {
        Material::Road
    } else if a < 7.0 {
        if y > 0.0 {
            Material::Parking
        } else {
            Material::Terrain
        }
    } else if a < 10.0 {
        Material::Sidewalk
    } else {
        Material::Terrain
    }
}

/// The ego vehicle's lane (world y) and speed (m/s).
pub const EGO_Y: f32 = -2.0;

/// A generated street: its primitives and the ego vehicle's speed.
#[derive(Clone, Debug)]
pub struct Scene {
    /// every primitive, at time 0
    pub objects: Vec<Object>,
    /// the ego vehicle's speed along +x, in m/s
    pub ego_speed: f32,
}

fn bx(x0: f32, x1: f32, y0: f32, y1: f32, z0: f32, z1: f32) -> Shape {
    Shape::Box {
        min: [x0.min(x1), y0.min(y1), z0],
        max: [x0.max(x1), y0.max(y1), z1],
    }
}

/// Generates the street of one sequence, covering world x in [x_min, x_max].
pub fn generate(rng: &mut Rng, x_min: f32, x_max: f32) -> Scene {
    let mut objects = Vec::new();
    let mut next_instance = 1u16;
    let mut thing =
        |objects: &mut Vec<Object>, shapes: &[Shape], material: Material, speed: f32| {
            let instance = next_instance;
            next_instance = next_instance.wrapping_add(1).max(1);
            for &shape in shapes {
                objects.push(Object {
                    shape,
                    material,
                    instance,
                    speed,
                });
            }
        };
    let stuff = |objects: &mut Vec<Object>, shape: Shape, material: Material| {
        objects.push(Object {
            shape,
            material,
            instance: 0,
            speed: 0.0,
        });
    };
    let ego_speed = rng.range(7.0, 11.0) as f32;
    for side in [-1.0f32, 1.0] {
        // buildings, hedges and fences behind the sidewalk
        let mut x = x_min;
        while x < x_max {
            let len = rng.range(8.0, 26.0) as f32;
            if rng.chance(0.55) {
                let near = 11.0 + rng.range(0.0, 4.0) as f32;
                let depth = rng.range(8.0, 16.0) as f32;
                let h = rng.range(6.0, 20.0) as f32;
                stuff(
                    &mut objects,
                    bx(x, x + len, side * near, side * (near + depth), 0.0, h),
                    Material::Building,
                );
            } else {
                let h = rng.range(1.2, 3.0) as f32;
                stuff(
                    &mut objects,
                    bx(x, x + len, side * 10.6, side * 13.5, 0.0, h),
                    Material::Vegetation,
                );
                let mut tx = x + 2.0;
                while tx < x + len {
                    let r = rng.range(2.0, 4.0) as f32;
                    let ty = side * rng.range(15.0, 20.0) as f32;
                    let th = rng.range(2.5, 5.0) as f32;
                    stuff(
                        &mut objects,
                        Shape::Cylinder {
                            c: [tx, ty],
                            r: 0.3,
                            z0: 0.0,
                            z1: th + 0.5,
                        },
                        Material::Trunk,
                    );
                    stuff(
                        &mut objects,
                        Shape::Sphere {
                            c: [tx, ty, th + r * 0.8],
                            r,
                        },
                        Material::Vegetation,
                    );
                    tx += rng.range(4.0, 9.0) as f32;
                }
            }
            x += len;
            let gap = rng.range(2.0, 12.0) as f32;
            if rng.chance(0.6) {
                let h = rng.range(1.0, 1.8) as f32;
                stuff(
                    &mut objects,
                    bx(x, x + gap, side * 10.2, side * 10.35, 0.0, h),
                    Material::Fence,
                );
            }
            x += gap;
        }
        // street trees on the sidewalk edge
        let mut x = x_min + rng.range(0.0, 8.0) as f32;
        while x < x_max {
            if rng.chance(0.8) {
                let th = rng.range(2.2, 3.8) as f32;
                let r = rng.range(1.8, 3.2) as f32;
                let y = side * 9.4;
                stuff(
                    &mut objects,
                    Shape::Cylinder {
                        c: [x, y],
                        r: 0.18,
                        z0: 0.0,
                        z1: th + 0.3,
                    },
                    Material::Trunk,
                );
                stuff(
                    &mut objects,
                    Shape::Sphere {
                        c: [x, y, th + r * 0.75],
                        r,
                    },
                    Material::Vegetation,
                );
            }
            x += rng.range(7.0, 14.0) as f32;
        }
        // poles and traffic signs at the kerb
        let mut x = x_min + rng.range(0.0, 20.0) as f32;
        while x < x_max {
            let y = side * 7.3;
            stuff(
                &mut objects,
                Shape::Cylinder {
                    c: [x, y],
                    r: 0.1,
                    z0: 0.0,
                    z1: 6.5,
                },
                Material::Pole,
            );
            if rng.chance(0.45) {
                stuff(
                    &mut objects,
                    bx(x - 0.04, x + 0.04, y - 0.4, y + 0.4, 2.2, 2.9),
                    Material::TrafficSign,
                );
            }
            x += rng.range(16.0, 34.0) as f32;
        }
        // people on the sidewalk
        let mut x = x_min + rng.range(0.0, 15.0) as f32;
        while x < x_max {
            if rng.chance(0.55) {
                let y = side * rng.range(7.6, 9.6) as f32;
                let speed = if rng.chance(0.5) { 1.3 } else { -1.3 } * rng.range(0.0, 1.0) as f32;
                thing(
                    &mut objects,
                    &[Shape::Cylinder {
                        c: [x, y],
                        r: 0.25,
                        z0: 0.0,
                        z1: 1.75,
                    }],
                    Material::Person,
                    speed,
                );
            }
            x += rng.range(8.0, 30.0) as f32;
        }
    }
    // parked cars in the parking lane (+y side)
    let mut x = x_min;
    while x < x_max {
        if rng.chance(0.6) {
            let shapes = car(x, 5.75, rng.range(4.0, 4.8) as f32, 1.8);
            thing(&mut objects, &shapes, Material::Car, 0.0);
        }
        x += rng.range(5.5, 9.0) as f32;
    }
    // traffic: the ego lane (same speed as the ego, kept clear around it) and the opposite lane
    for (lane_y, spacing) in [(EGO_Y, (14.0, 45.0)), (2.2, (15.0, 50.0))] {
        let mut x = x_min + rng.range(0.0, 20.0) as f32;
        while x < x_max {
            let speed = if lane_y == EGO_Y {
                ego_speed
            } else {
                -rng.range(8.0, 13.0) as f32
            };
            let clear = lane_y != EGO_Y || !(-12.0..12.0).contains(&(x - x_min - 100.0));
            if clear {
                if rng.chance(0.15) {
                    let l = rng.range(6.5, 9.0) as f32;
                    let shapes = [
                        bx(
                            x - l / 2.0,
                            x + l / 2.0 - 2.0,
                            lane_y - 1.25,
                            lane_y + 1.25,
                            0.35,
                            3.4,
                        ),
                        bx(
                            x + l / 2.0 - 1.9,
                            x + l / 2.0,
                            lane_y - 1.2,
                            lane_y + 1.2,
                            0.35,
                            2.7,
                        ),
                    ];
                    thing(&mut objects, &shapes, Material::Truck, speed);
                } else {
                    let shapes = car(x, lane_y, rng.range(4.0, 4.8) as f32, 1.8);
                    thing(&mut objects, &shapes, Material::MovingCar, speed);
                }
            }
            x += rng.range(spacing.0, spacing.1) as f32;
        }
    }
    // cyclists at the right road edge
    let mut x = x_min + rng.range(0.0, 40.0) as f32;
    while x < x_max {
        let shape = bx(x - 0.85, x + 0.85, -4.0, -3.5, 0.0, 1.75);
        thing(
            &mut objects,
            &[shape],
            Material::Bicyclist,
            rng.range(3.0, 6.0) as f32,
        );
        x += rng.range(30.0, 90.0) as f32;
    }
    Scene { objects, ego_speed }
}

fn car(x: f32, y: f32, l: f32, w: f32) -> [Shape; 2] {
    [
        bx(
            x - l / 2.0,
            x + l / 2.0,
            y - w / 2.0,
            y + w / 2.0,
            0.25,
            1.0,
        ),
        bx(
            x - l / 2.0 + 0.7,
            x + l / 2.0 - 1.0,
            y - w / 2.0 + 0.1,
            y + w / 2.0 - 0.1,
            1.0,
            1.48,
        ),
    ]
}
