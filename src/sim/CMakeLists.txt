# cml::sim: the MuJoCo robot
