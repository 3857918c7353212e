//! Discrete element method actor: 2D disks and 3D spheres (Hurley 2015 ch. 2.4, 4)
