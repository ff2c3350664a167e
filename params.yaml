# Parameters of the car-trailer model: Table 1 of the exercise.
# Each entry has a value, its unit and a description. labkit.load_params() validates this file;
# vx (the forward speed) is not a parameter here: it is chosen at run time.
mc:
  value: 1700
  unit: kg
  description: Car mass
Ic:
  value: 2000
  unit: kg m^2
  description: Car yaw moment of inertia about its centre of mass
l1c:
  value: 1.5
  unit: m
  description: Distance from the car centre of mass to the front axle
l2c:
  value: 1.7
  unit: m
  description: Distance from the car centre of mass to the rear axle
l3c:
  value: 2.9
  unit: m
  description: Distance from the car centre of mass back to the hitch
mt:
  value: 2000
  unit: kg
  description: Trailer mass
It:
  value: 3000
  unit: kg m^2
  description: Trailer yaw moment of inertia about its centre of mass
l1t:
  value: 6
  unit: m
  description: Distance from the trailer centre of mass forward to the hitch
l2t:
  value: 0
  unit: m
  description: Distance from the trailer centre of mass back to the trailer axle (negative if the axle is ahead of it)
kf:
  value: 40000
  unit: N/rad
  description: Cornering stiffness of one front tire
kr:
  value: 40000
  unit: N/rad
  description: Cornering stiffness of one rear tire
kt:
  value: 40000
  unit: N/rad
  description: Cornering stiffness of one trailer tire
