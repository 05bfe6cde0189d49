<routes>
  <!-- synth_long: written by python tools/make_route_sets.py; format in docs/closed_loop_routes.md -->
  <route id="0" town="Synth201" map_seed="201" vehicles="32" walkers="40">
    <waypoint x="108.753" y="118.250" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="52.000" y="178.250" z="0.000" />
    <waypoint x="1.750" y="172.000" z="0.000" />
    <waypoint x="8.000" y="121.750" z="0.000" />
    <waypoint x="68.000" y="121.750" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="178.250" y="128.000" z="0.000" />
    <waypoint x="172.000" y="178.250" z="0.000" />
    <waypoint x="112.000" y="178.250" z="0.000" />
    <waypoint x="61.750" y="172.000" z="0.000" />
    <waypoint x="61.750" y="112.000" z="0.000" />
    <waypoint x="61.750" y="52.000" z="0.000" />
    <waypoint x="52.000" y="-1.750" z="0.000" />
    <waypoint x="-1.750" y="8.000" z="0.000" />
    <waypoint x="-1.750" y="68.000" z="0.000" />
    <waypoint x="8.000" y="121.750" z="0.000" />
    <waypoint x="11.000" y="121.750" z="0.000" />
    <scenario type="RedLightRunner" s="44.0" />
    <scenario type="ObstacleInLane" s="140.0" />
    <scenario type="LeadingVehicleBrake" s="310.9" />
    <scenario type="PedestrianCrossing" s="528.9" />
  </route>
  <route id="1" town="Synth202" map_seed="202" vehicles="32" walkers="40">
    <waypoint x="15.866" y="181.750" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="178.250" y="128.000" z="0.000" />
    <waypoint x="172.000" y="178.250" z="0.000" />
    <waypoint x="112.000" y="178.250" z="0.000" />
    <waypoint x="61.750" y="172.000" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="1.750" y="112.000" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="8.000" y="1.750" z="0.000" />
    <waypoint x="58.250" y="8.000" z="0.000" />
    <waypoint x="52.000" y="58.250" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="8.000" y="1.750" z="0.000" />
    <waypoint x="58.250" y="8.000" z="0.000" />
    <waypoint x="68.000" y="61.750" z="0.000" />
    <waypoint x="128.000" y="61.750" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="181.750" y="49.000" z="0.000" />
    <scenario type="RedLightRunner" s="160.0" />
    <scenario type="PedestrianCrossing" s="928.7" />
    <scenario type="LeadingVehicleBrake" s="977.7" />
  </route>
  <route id="2" town="Synth203" map_seed="203" vehicles="32" walkers="40">
    <waypoint x="72.592" y="1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="128.000" y="61.750" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="172.000" y="-1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="52.000" y="178.250" z="0.000" />
    <waypoint x="1.750" y="172.000" z="0.000" />
    <waypoint x="8.000" y="121.750" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="112.000" y="118.250" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="58.250" y="145.207" z="0.000" />
    <scenario type="PedestrianCrossing" s="187.9" />
    <scenario type="ObstacleInLane" s="706.8" />
    <scenario type="LeadingVehicleBrake" s="901.7" />
  </route>
  <route id="3" town="Synth204" map_seed="204" vehicles="32" walkers="40">
    <waypoint x="78.040" y="1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="118.250" y="68.000" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="181.750" y="112.000" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="172.000" y="-1.750" z="0.000" />
    <waypoint x="112.000" y="-1.750" z="0.000" />
    <waypoint x="58.250" y="8.000" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="1.750" y="112.000" z="0.000" />
    <waypoint x="8.000" y="61.750" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="-1.750" y="128.000" z="0.000" />
    <waypoint x="-1.750" y="168.119" z="0.000" />
    <scenario type="ObstacleInLane" s="253.9" />
    <scenario type="LeadingVehicleBrake" s="434.9" />
    <scenario type="RedLightRunner" s="515.9" />
    <scenario type="PedestrianCrossing" s="610.9" />
  </route>
  <route id="4" town="Synth205" map_seed="205" vehicles="32" walkers="40">
    <waypoint x="1.750" y="49.143" z="0.000" />
    <waypoint x="8.000" y="1.750" z="0.000" />
    <waypoint x="68.000" y="1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="121.750" y="112.000" z="0.000" />
    <waypoint x="128.000" y="61.750" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="172.000" y="-1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="58.250" y="71.000" z="0.000" />
    <scenario type="PedestrianCrossing" s="79.0" />
    <scenario type="ObstacleInLane" s="249.9" />
    <scenario type="RedLightRunner" s="330.9" />
    <scenario type="LeadingVehicleBrake" s="668.8" />
  </route>
  <route id="5" town="Synth201" map_seed="201" vehicles="32" walkers="40">
    <waypoint x="104.844" y="-1.750" z="0.000" />
    <waypoint x="58.250" y="8.000" z="0.000" />
    <waypoint x="52.000" y="58.250" z="0.000" />
    <waypoint x="-1.750" y="68.000" z="0.000" />
    <waypoint x="-1.750" y="128.000" z="0.000" />
    <waypoint x="8.000" y="181.750" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="178.250" y="128.000" z="0.000" />
    <waypoint x="172.000" y="178.250" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="112.000" y="118.250" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="52.000" y="178.250" z="0.000" />
    <waypoint x="1.750" y="172.000" z="0.000" />
    <waypoint x="1.750" y="112.000" z="0.000" />
    <waypoint x="8.000" y="61.750" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="-1.750" y="128.000" z="0.000" />
    <waypoint x="8.000" y="181.750" z="0.000" />
    <waypoint x="61.750" y="172.000" z="0.000" />
    <waypoint x="61.750" y="160.415" z="0.000" />
    <scenario type="PedestrianCrossing" s="708.8" />
    <scenario type="ObstacleInLane" s="781.8" />
    <scenario type="RedLightRunner" s="1082.7" />
  </route>
  <route id="6" town="Synth202" map_seed="202" vehicles="32" walkers="40">
    <waypoint x="160.729" y="58.250" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="52.000" y="58.250" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="8.000" y="1.750" z="0.000" />
    <waypoint x="68.000" y="1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="118.250" y="68.000" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="178.250" y="128.000" z="0.000" />
    <waypoint x="172.000" y="178.250" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="121.750" y="160.810" z="0.000" />
    <scenario type="RedLightRunner" s="96.0" />
    <scenario type="LeadingVehicleBrake" s="294.0" />
    <scenario type="ObstacleInLane" s="409.9" />
  </route>
  <route id="7" town="Synth203" map_seed="203" vehicles="32" walkers="40">
    <waypoint x="181.750" y="166.581" z="0.000" />
    <waypoint x="172.000" y="118.250" z="0.000" />
    <waypoint x="118.250" y="128.000" z="0.000" />
    <waypoint x="128.000" y="181.750" z="0.000" />
    <waypoint x="181.750" y="172.000" z="0.000" />
    <waypoint x="181.750" y="112.000" z="0.000" />
    <waypoint x="172.000" y="58.250" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="61.750" y="52.000" z="0.000" />
    <waypoint x="68.000" y="1.750" z="0.000" />
    <waypoint x="128.000" y="1.750" z="0.000" />
    <waypoint x="178.250" y="8.000" z="0.000" />
    <waypoint x="172.000" y="58.250" z="0.000" />
    <waypoint x="118.250" y="68.000" z="0.000" />
    <waypoint x="112.000" y="118.250" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="-1.750" y="128.000" z="0.000" />
    <waypoint x="8.000" y="181.750" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="121.750" y="149.492" z="0.000" />
    <scenario type="RedLightRunner" s="103.0" />
    <scenario type="ObstacleInLane" s="192.0" />
    <scenario type="PedestrianCrossing" s="373.9" />
    <scenario type="LeadingVehicleBrake" s="831.8" />
  </route>
  <route id="8" town="Synth204" map_seed="204" vehicles="32" walkers="40">
    <waypoint x="118.250" y="17.343" z="0.000" />
    <waypoint x="118.250" y="68.000" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="181.750" y="112.000" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="172.000" y="-1.750" z="0.000" />
    <waypoint x="118.250" y="8.000" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="61.750" y="52.000" z="0.000" />
    <waypoint x="68.000" y="1.750" z="0.000" />
    <waypoint x="112.000" y="1.750" z="0.000" />
    <scenario type="PedestrianCrossing" s="127.0" />
    <scenario type="ObstacleInLane" s="200.0" />
    <scenario type="LeadingVehicleBrake" s="260.0" />
    <scenario type="RedLightRunner" s="456.9" />
  </route>
  <route id="9" town="Synth205" map_seed="205" vehicles="32" walkers="40">
    <waypoint x="178.250" y="138.426" z="0.000" />
    <waypoint x="172.000" y="178.250" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="121.750" y="112.000" z="0.000" />
    <waypoint x="128.000" y="61.750" z="0.000" />
    <waypoint x="181.750" y="52.000" z="0.000" />
    <waypoint x="172.000" y="-1.750" z="0.000" />
    <waypoint x="112.000" y="-1.750" z="0.000" />
    <waypoint x="52.000" y="-1.750" z="0.000" />
    <waypoint x="-1.750" y="8.000" z="0.000" />
    <waypoint x="-1.750" y="68.000" z="0.000" />
    <waypoint x="8.000" y="121.750" z="0.000" />
    <waypoint x="61.750" y="112.000" z="0.000" />
    <waypoint x="68.000" y="61.750" z="0.000" />
    <waypoint x="118.250" y="68.000" z="0.000" />
    <waypoint x="112.000" y="118.250" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="1.750" y="112.000" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="1.750" y="43.899" z="0.000" />
    <scenario type="PedestrianCrossing" s="302.9" />
    <scenario type="LeadingVehicleBrake" s="483.9" />
    <scenario type="RedLightRunner" s="912.8" />
  </route>
</routes>
