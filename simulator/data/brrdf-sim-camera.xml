<?xml version="1.0" encoding="utf-8"?>
<!-- brrdf-sim-camera.xml — GenICam description of the simulated rig camera (brrdf::sim::GigeCamera).
     Its registers live in Aravis' ArvFakeCamera, served over GVCP by our own handler
     (simulator/src/gvcp.cpp), so every register below is one the fake camera implements
     (src/arvfakecamera.h of Aravis 0.8.26) or one GigeCamera writes itself (0x140, temperature).
     Changes from Aravis' stock arv-fake-camera.xml: SFNC ExposureTime (µs, 10 µs…60 s; the stock
     file only has ExposureTimeAbs up to 10 s), Mono16 by default and Mono8 only besides, software
     trigger only, DeviceSerialNumber/DeviceUserID/DeviceTemperature, no binning, no gain (both
     would be registers the renderer ignores). -->
<RegisterDescription
	ModelName="SimCam"
	VendorName="brrdf"
	StandardNameSpace="None"
	SchemaMajorVersion="1"
	SchemaMinorVersion="0"
	SchemaSubMinorVersion="1"
	MajorVersion="1"
	MinorVersion="0"
	SubMinorVersion="0"
	ToolTip="brrdf-sim cooled monochrome camera"
	ProductGuid="0"
	VersionGuid="0"
	xmlns="http://www.genicam.org/GenApi/Version_1_0"
	xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
	xsi:schemaLocation="http://www.genicam.org/GenApi/Version_1_0 GenApiSchema.xsd">

	<Category Name="Root" NameSpace="Standard">
		<pFeature>DeviceControl</pFeature>
		<pFeature>ImageFormatControl</pFeature>
		<pFeature>AcquisitionControl</pFeature>
		<pFeature>TransportLayerControl</pFeature>
	</Category>

	<!-- Device control: strings live in the GigE Vision bootstrap registers. -->

	<Category Name="DeviceControl" NameSpace="Standard">
		<pFeature>DeviceVendorName</pFeature>
		<pFeature>DeviceModelName</pFeature>
		<pFeature>DeviceManufacturerInfo</pFeature>
		<pFeature>DeviceVersion</pFeature>
		<pFeature>DeviceID</pFeature>
		<pFeature>DeviceSerialNumber</pFeature>
		<pFeature>DeviceUserID</pFeature>
		<pFeature>DeviceTemperature</pFeature>
	</Category>

	<StringReg Name="DeviceVendorName" NameSpace="Standard">
		<Address>0x48</Address>
		<Length>32</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceModelName" NameSpace="Standard">
		<Address>0x68</Address>
		<Length>32</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceVersion" NameSpace="Standard">
		<Address>0x88</Address>
		<Length>32</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceManufacturerInfo" NameSpace="Standard">
		<Address>0xa8</Address>
		<Length>48</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceID" NameSpace="Standard">
		<Address>0xd8</Address>
		<Length>16</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceSerialNumber" NameSpace="Standard">
		<Address>0xd8</Address>
		<Length>16</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<StringReg Name="DeviceUserID" NameSpace="Standard">
		<Address>0xe8</Address>
		<Length>16</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
	</StringReg>

	<Float Name="DeviceTemperature" NameSpace="Standard">
		<Description>Sensor temperature, degrees Celsius.</Description>
		<pValue>DeviceTemperatureRegister</pValue>
		<Unit>C</Unit>
	</Float>

	<FloatReg Name="DeviceTemperatureRegister" NameSpace="Custom">
		<Address>0x140</Address>
		<Length>4</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
		<Endianess>BigEndian</Endianess>
	</FloatReg>

	<!-- Image format control -->

	<Category Name="ImageFormatControl" NameSpace="Standard">
		<pFeature>SensorWidth</pFeature>
		<pFeature>SensorHeight</pFeature>
		<pFeature>OffsetX</pFeature>
		<pFeature>OffsetY</pFeature>
		<pFeature>Width</pFeature>
		<pFeature>Height</pFeature>
		<pFeature>PixelFormat</pFeature>
	</Category>

	<Integer Name="SensorWidth" NameSpace="Standard">
		<Description>Full width of the image sensor, pixels.</Description>
		<pValue>SensorWidthRegister</pValue>
	</Integer>

	<IntReg Name="SensorWidthRegister" NameSpace="Custom">
		<Address>0x11c</Address>
		<Length>4</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="SensorHeight" NameSpace="Standard">
		<Description>Full height of the image sensor, pixels.</Description>
		<pValue>SensorHeightRegister</pValue>
	</Integer>

	<IntReg Name="SensorHeightRegister" NameSpace="Custom">
		<Address>0x118</Address>
		<Length>4</Length>
		<AccessMode>RO</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="OffsetX" NameSpace="Standard">
		<Description>X offset of the image, pixels.</Description>
		<pValue>OffsetXRegister</pValue>
		<Min>0</Min>
		<pMax>SensorWidth</pMax>
		<Inc>1</Inc>
	</Integer>

	<IntReg Name="OffsetXRegister" NameSpace="Custom">
		<Address>0x130</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="OffsetY" NameSpace="Standard">
		<Description>Y offset of the image, pixels.</Description>
		<pValue>OffsetYRegister</pValue>
		<Min>0</Min>
		<pMax>SensorHeight</pMax>
		<Inc>1</Inc>
	</Integer>

	<IntReg Name="OffsetYRegister" NameSpace="Custom">
		<Address>0x134</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="Width" NameSpace="Standard">
		<Description>Width of the image, pixels. Set only while acquisition is stopped.</Description>
		<pValue>WidthRegister</pValue>
		<Min>1</Min>
		<pMax>SensorWidth</pMax>
		<Inc>1</Inc>
	</Integer>

	<IntReg Name="WidthRegister" NameSpace="Custom">
		<Address>0x100</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="Height" NameSpace="Standard">
		<Description>Height of the image, pixels. Set only while acquisition is stopped.</Description>
		<pValue>HeightRegister</pValue>
		<Min>1</Min>
		<pMax>SensorHeight</pMax>
		<Inc>1</Inc>
	</Integer>

	<IntReg Name="HeightRegister" NameSpace="Custom">
		<Address>0x104</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- Values are PFNC codes: Mono8 0x01080001, Mono16 0x01100007. -->
	<Enumeration Name="PixelFormat" NameSpace="Standard">
		<DisplayName>Pixel format</DisplayName>
		<EnumEntry Name="Mono16" NameSpace="Standard">
			<Value>17825799</Value>
		</EnumEntry>
		<EnumEntry Name="Mono8" NameSpace="Standard">
			<Value>17301505</Value>
		</EnumEntry>
		<pValue>PixelFormatRegister</pValue>
	</Enumeration>

	<IntReg Name="PixelFormatRegister" NameSpace="Custom">
		<Address>0x128</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- Acquisition control -->

	<Category Name="AcquisitionControl" NameSpace="Standard">
		<pFeature>AcquisitionMode</pFeature>
		<pFeature>AcquisitionStart</pFeature>
		<pFeature>AcquisitionStop</pFeature>
		<pFeature>AcquisitionFrameRate</pFeature>
		<pFeature>TriggerSelector</pFeature>
		<pFeature>TriggerMode</pFeature>
		<pFeature>TriggerSource</pFeature>
		<pFeature>TriggerActivation</pFeature>
		<pFeature>TriggerSoftware</pFeature>
		<pFeature>ExposureTime</pFeature>
	</Category>

	<Command Name="AcquisitionStart" NameSpace="Standard">
		<pValue>AcquisitionCommandRegister</pValue>
		<CommandValue>1</CommandValue>
	</Command>

	<Command Name="AcquisitionStop" NameSpace="Standard">
		<pValue>AcquisitionCommandRegister</pValue>
		<CommandValue>0</CommandValue>
	</Command>

	<IntReg Name="AcquisitionCommandRegister" NameSpace="Custom">
		<Address>0x124</Address>
		<Length>4</Length>
		<AccessMode>WO</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="AcquisitionMode" NameSpace="Standard">
		<EnumEntry Name="Continuous" NameSpace="Standard">
			<Value>1</Value>
		</EnumEntry>
		<EnumEntry Name="SingleFrame" NameSpace="Standard">
			<Value>2</Value>
		</EnumEntry>
		<EnumEntry Name="MultiFrame" NameSpace="Standard">
			<Value>3</Value>
		</EnumEntry>
		<pValue>AcquisitionModeRegister</pValue>
	</Enumeration>

	<IntReg Name="AcquisitionModeRegister" NameSpace="Custom">
		<Address>0x12c</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Float Name="AcquisitionFrameRate" NameSpace="Standard">
		<Description>Free-run frame rate, frames per second (TriggerMode Off).</Description>
		<pValue>AcquisitionFrameRateConverter</pValue>
		<Min>0.1</Min>
		<Max>1000</Max>
		<Unit>Hz</Unit>
	</Float>

	<Converter Name="AcquisitionFrameRateConverter" NameSpace="Custom">
		<FormulaTo>(1000000 / FROM)</FormulaTo>
		<FormulaFrom>(1000000 / TO)</FormulaFrom>
		<pValue>AcquisitionFramePeriod</pValue>
	</Converter>

	<Integer Name="AcquisitionFramePeriod" NameSpace="Custom">
		<pValue>AcquisitionFramePeriodRegister</pValue>
		<Min>1000</Min>
		<Max>10000000</Max>
	</Integer>

	<IntReg Name="AcquisitionFramePeriodRegister" NameSpace="Custom">
		<Address>0x138</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerSelector" NameSpace="Standard">
		<EnumEntry Name="FrameStart" NameSpace="Standard">
			<Value>0</Value>
		</EnumEntry>
		<pValue>TriggerSelectorInteger</pValue>
	</Enumeration>

	<Integer Name="TriggerSelectorInteger" NameSpace="Custom">
		<Value>0</Value>
	</Integer>

	<Enumeration Name="TriggerMode" NameSpace="Standard">
		<EnumEntry Name="Off" NameSpace="Standard">
			<Value>0</Value>
		</EnumEntry>
		<EnumEntry Name="On" NameSpace="Standard">
			<Value>1</Value>
		</EnumEntry>
		<pValue>TriggerModeRegister</pValue>
	</Enumeration>

	<IntReg Name="TriggerModeRegister" NameSpace="Custom">
		<Address>0x300</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- The fake camera fires on a software trigger only when this register reads 1. -->
	<Enumeration Name="TriggerSource" NameSpace="Standard">
		<EnumEntry Name="Software" NameSpace="Standard">
			<Value>1</Value>
		</EnumEntry>
		<pValue>TriggerSourceRegister</pValue>
	</Enumeration>

	<IntReg Name="TriggerSourceRegister" NameSpace="Custom">
		<Address>0x304</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerActivation" NameSpace="Standard">
		<EnumEntry Name="RisingEdge" NameSpace="Standard">
			<Value>0</Value>
		</EnumEntry>
		<pValue>TriggerActivationRegister</pValue>
	</Enumeration>

	<IntReg Name="TriggerActivationRegister" NameSpace="Custom">
		<Address>0x308</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<Command Name="TriggerSoftware" NameSpace="Standard">
		<Description>Exposes one frame (TriggerMode On, TriggerSource Software).</Description>
		<pValue>TriggerSoftwareCommandRegister</pValue>
		<CommandValue>1</CommandValue>
	</Command>

	<IntReg Name="TriggerSoftwareCommandRegister" NameSpace="Custom">
		<Address>0x30c</Address>
		<Length>4</Length>
		<AccessMode>WO</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- The fake camera hands register 0x120 to the renderer as whole microseconds. -->
	<Float Name="ExposureTime" NameSpace="Standard">
		<Description>Exposure duration, microseconds.</Description>
		<pValue>ExposureTimeConverter</pValue>
		<Min>10.0</Min>
		<Max>60000000.0</Max>
		<Unit>us</Unit>
	</Float>

	<!-- Pre-SFNC 2.0 name, for clients that look for it. -->
	<Float Name="ExposureTimeAbs" NameSpace="Standard">
		<pValue>ExposureTimeConverter</pValue>
		<Min>10.0</Min>
		<Max>60000000.0</Max>
		<Unit>us</Unit>
	</Float>

	<Converter Name="ExposureTimeConverter" NameSpace="Custom">
		<FormulaTo>FROM</FormulaTo>
		<FormulaFrom>TO</FormulaFrom>
		<pValue>ExposureTimeRegister</pValue>
	</Converter>

	<IntReg Name="ExposureTimeRegister" NameSpace="Custom">
		<Address>0x120</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- Transport layer control -->

	<Category Name="TransportLayerControl" NameSpace="Standard">
		<pFeature>PayloadSize</pFeature>
	</Category>

	<IntSwissKnife Name="PayloadSize" NameSpace="Standard">
		<pVariable Name="WIDTH">Width</pVariable>
		<pVariable Name="HEIGHT">Height</pVariable>
		<pVariable Name="PIXELFORMAT">PixelFormat</pVariable>
		<Formula>WIDTH * HEIGHT * ((PIXELFORMAT>>16)&amp;0xFF) / 8</Formula>
	</IntSwissKnife>

	<Integer Name="TLParamsLocked">
		<Visibility>Invisible</Visibility>
		<Value>0</Value>
		<Min>0</Min>
		<Max>1</Max>
	</Integer>

	<Port Name="Device" NameSpace="Standard">
	</Port>

</RegisterDescription>
